"""The scene files: the default reproduces the paper's scene (docs/scene.md); bad files fail
clearly; arm types come from conf/arm_type exactly as Hydra composes them."""

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from hydra import compose, initialize_config_dir

from mammrl.paths import conf_dir
from mammrl.scene import SceneError, available_scenes, load_scene, load_scene_spec, parse_scene_spec
from tests.conftest import SCENES

RX_M90 = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]


def _raw(name: str) -> dict:
    return yaml.safe_load((conf_dir() / "scene" / f"{name}.yaml").read_text())


def _dual_arm_dict():
    """dual_arm.yaml with its arm type written in place of its defaults list."""
    data = _raw("dual_arm")
    assert data.pop("defaults") == [{"/arm_type@arm_types.omx3": "omx3"}, "_self_"]
    data["arm_types"] = {"omx3": yaml.safe_load((conf_dir() / "arm_type" / "omx3.yaml").read_text())}
    return data


def _write(tmp_path: Path, data: dict, name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_dual_arm_matches_reference_tables():
    spec = load_scene_spec("dual_arm")
    assert [a.pos for a in spec.arms] == [(0, 0, 0), (0, 0.35, 0)]
    omx = spec.arm_types["omx3"]
    assert [f.pos for f in omx.frames] == [(0, 0, 0.036), (0, 0, 0.0405), (0.128, 0.024, 0), (0.124, 0, 0)]
    assert np.allclose(omx.frames[1].rot, RX_M90)
    limits_deg = [(f.joint.low, f.joint.high) for f in omx.frames if f.joint]
    assert np.allclose(np.degrees(limits_deg), [(-140, 140), (-180, -45), (45, 150)])
    assert all(f.joint.axis == (0, 0, 1) for f in omx.frames if f.joint)
    assert omx.frames[3].joint is None  # wrist locked
    table = [  # frame, centre, size: the reference's box table
        ("base", (-0.012, 0, 0.017), (0.0465, 0.0285, 0.034)),
        ("F0", (0, 0, 0.027), (0.0285, 0.037, 0.054)),
        ("F1", (0.065, 0, 0), (0.130, 0.028, 0.035)),
        ("F1", (0.125, 0.013, 0), (0.034, 0.057, 0.037)),
        ("F2", (0.063, 0, 0), (0.146, 0.028, 0.035)),
        ("F3", (0.073, -0.005, 0), (0.147, 0.068, 0.129)),
    ]
    assert [(b.frame, b.center, b.size) for b in omx.boxes] == table
    assert set(omx.self_pairs) == {(0, 2), (0, 3), (0, 4), (0, 5), (1, 3), (1, 4), (1, 5), (2, 5), (3, 5)}
    obstacles = {o.name: (o.center, o.size) for o in spec.obstacles}
    assert obstacles == {
        "bar": ((0.25, 0.18, 0.5), (0.05, 0.05, 1.0)),
        "floor": ((0, 0, -0.002), (1.6, 1.6, 0.002)),
    }
    assert spec.sat_eps == 1e-6
    assert spec.dof == 6


@pytest.mark.parametrize(
    "name,dof,arms",
    [
        ("dual_arm", 6, 2),
        ("dual_arm_free", 6, 2),
        ("dual_arm_4dof", 8, 2),
        ("triple_arm", 9, 3),
        ("quad_arm", 12, 4),
        ("hex_arm", 18, 6),
    ],
)
def test_shipped_scenes_dimensions(name, dof, arms):
    scene = load_scene(name)
    assert scene.dof == dof and len(scene.arm_names) == arms
    assert scene.joint_low.shape == scene.joint_high.shape == (dof,)
    # every arm-arm box pair is checked, plus self pairs and obstacles
    per_arm = [len(scene.spec.arm_types[a.type].boxes) for a in scene.spec.arms]
    n_arm = sum(per_arm)
    cross = (n_arm**2 - sum(k**2 for k in per_arm)) // 2
    self_pairs = sum(len(scene.spec.arm_types[a.type].self_pairs) for a in scene.spec.arms)
    assert len(scene.pairs) == self_pairs + cross + n_arm * len(scene.spec.obstacles)


def test_4dof_wrist_at_zero_is_the_3dof_arm():
    """q4 = 0 (inside the wrist's range, strictly) puts every box of the 4-DOF arm where the
    paper's 3-DOF arm, its wrist locked, has it; the wrist's limits are the scene's limits."""
    four, three = (
        load_scene("dual_arm_4dof", dtype=torch.float64),
        load_scene("dual_arm", dtype=torch.float64),
    )
    q3 = three.sample_uniform(32, torch.Generator().manual_seed(2))
    zero = torch.zeros(32, 1, dtype=torch.float64)
    q4 = torch.cat([q3[:, :3], zero, q3[:, 3:], zero], dim=1)
    assert four.within_limits(q4).all()
    c4, r4, h4 = four.boxes(q4)
    c3, r3, h3 = three.boxes(q3)
    assert four.box_names == three.box_names
    torch.testing.assert_close(c4, c3)
    torch.testing.assert_close(r4, r3)
    torch.testing.assert_close(h4, h3)
    wrist = four.spec.arm_types["omx4"].frames[3].joint
    for arm in ("arm1", "arm2"):
        j = four.joint_names.index(f"{arm}/F3")
        assert (float(four.joint_low[j]), float(four.joint_high[j])) == (wrist.low, wrist.high)
        assert wrist.low < 0 < wrist.high


def test_unknown_scene_name_lists_the_options():
    with pytest.raises(SceneError, match=r"unknown scene 'nope'.*dual_arm"):
        load_scene("nope")


def test_missing_scene_file():
    with pytest.raises(SceneError, match="does not exist"):
        load_scene("/no/such/scene.yaml")


@pytest.mark.parametrize(
    "mutate,message",
    [
        (lambda d: d.pop("arms"), r"top level: missing field 'arms'"),
        (lambda d: d["arms"][1].pop("type"), r"arms\[1\]: missing field 'type'"),
        (lambda d: d["arm_types"]["omx3"]["boxes"][2].pop("size"), r"boxes\[2\]: missing field 'size'"),
        (lambda d: d["arm_types"]["omx3"]["frames"][0].pop("pos"), r"frames\[0\]: missing field 'pos'"),
        (
            lambda d: d["arm_types"]["omx3"]["frames"][0]["joint"].pop("range"),
            r"joint: missing field 'range'",
        ),
        (lambda d: d["arms"][0].update(type="ur5"), r"unknown arm type 'ur5'"),
        (lambda d: d["arm_types"]["omx3"]["boxes"][0].update(frame="F9"), r"unknown frame 'F9'"),
        (lambda d: d["arm_types"]["omx3"]["boxes"][0].update(size=[1, 2]), r"expected 3 numbers"),
        (lambda d: d["arm_types"]["omx3"]["boxes"][0].update(size=[1, -2, 1]), r"sizes must be > 0"),
        (lambda d: d["arm_types"]["omx3"]["boxes"][0].update(center=["a", 0, 0]), r"expected 3 numbers"),
        (lambda d: d["obstacles"][0].update(center=[0, float("nan"), 0]), r"must be finite"),
        (lambda d: d["arm_types"]["omx3"]["frames"][0]["joint"].update(range=[1, -1]), r"low < high"),
        (
            lambda d: d["arm_types"]["omx3"]["frames"][1].update(rot=[[1, 0, 0], [0, 1, 0], [0, 1, 0]]),
            r"proper rotation",
        ),
        (
            lambda d: d["arm_types"]["omx3"]["self_collision_pairs"].append(["base", "elbow"]),
            r"unknown box 'elbow'",
        ),
        (
            lambda d: d["arms"].append({"name": "arm1", "type": "omx3", "pos": [1, 1, 0]}),
            r"duplicate name 'arm1'",
        ),
    ],
)
def test_bad_scene_file_names_the_field(tmp_path: Path, mutate, message):
    data = _dual_arm_dict()
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(SceneError, match=message) as err:
        load_scene(path)
    assert str(path) in str(err.value)


def test_not_yaml(tmp_path: Path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: [unclosed\n")
    with pytest.raises(SceneError, match="not valid YAML"):
        load_scene(path)


def test_scene_always_in_collision_is_rejected():
    data = _dual_arm_dict()
    data["obstacles"].append({"name": "block", "center": [0, 0, 0.017], "size": [0.1, 0.1, 0.1]})
    with pytest.raises(SceneError, match=r"in collision for every q.*arm1/base.*block"):
        load_scene(parse_scene_spec(data, "inline"))


def test_rpy_and_matrix_rotations_agree():
    data = _dual_arm_dict()
    frame = data["arm_types"]["omx3"]["frames"][1]
    frame.pop("rot")
    frame["rpy"] = [-math.pi / 2, 0, 0]
    spec = parse_scene_spec(data)
    assert np.allclose(spec.arm_types["omx3"].frames[1].rot, RX_M90, atol=1e-15)


@pytest.mark.parametrize("name", SCENES)
def test_shipped_scene_loads_by_path(name):
    assert load_scene(conf_dir() / "scene" / f"{name}.yaml").dof == load_scene(name).dof


def test_fingerprint_ignores_the_source_but_not_the_geometry(tmp_path: Path):
    a = load_scene_spec("dual_arm")
    data = _dual_arm_dict()
    b = parse_scene_spec(data, "elsewhere")
    assert a == b and a.fingerprint() == b.fingerprint() and a.source != b.source
    data["obstacles"][0]["center"] = [0.25, 0.18, 0.51]
    c = parse_scene_spec(data, "moved bar")
    assert c != a and c.fingerprint() != a.fingerprint()


# --------------------------------------------------------------------------- unknown keys and numbers


def _omx3(d):
    return d["arm_types"]["omx3"]


@pytest.mark.parametrize(
    "mutate,message",
    [
        (
            lambda d: d.update(obstacle=d.pop("obstacles")),
            r"top level: unknown key 'obstacle'; did you mean 'obstacles'\?",
        ),
        (
            lambda d: d["obstacles"][0].update(rpyy=[0, 0, 0.5]),
            r"obstacles\[0\]: unknown key 'rpyy'; did you mean 'rpy'\? "
            r"\(known keys: \['center', 'motion', 'name', 'random', 'rot', 'rpy', 'size'\]\)",
        ),
        (
            lambda d: _omx3(d)["frames"][0]["joint"].update(limit=[-1, 1]),
            r"arm_types\.omx3\.frames\[0\]\.joint: unknown key 'limit' "
            r"\(known keys: \['acceleration', 'axis', 'name', 'range', 'velocity'\]\)",
        ),
        (
            lambda d: _omx3(d)["frames"][1]["joint"].update(velocity=-4.8),
            r"arm_types\.omx3\.frames\[1\]\.joint\.velocity: must be > 0, got -4\.8",
        ),
        (
            lambda d: _omx3(d)["frames"][2]["joint"].update(acceleration=float("nan")),
            r"arm_types\.omx3\.frames\[2\]\.joint\.acceleration: value must be finite, got nan",
        ),
        (
            lambda d: _omx3(d)["frames"][0]["joint"].update(velocity="fast"),
            r"arm_types\.omx3\.frames\[0\]\.joint\.velocity: expected a number, got 'fast'",
        ),
        (
            lambda d: _omx3(d)["boxes"][1].update(centre=_omx3(d)["boxes"][1].pop("center")),
            r"arm_types\.omx3\.boxes\[1\]: unknown key 'centre'; did you mean 'center'\?",
        ),
        (
            lambda d: _omx3(d).update(self_colision_pairs=_omx3(d).pop("self_collision_pairs")),
            r"arm_types\.omx3: unknown key 'self_colision_pairs'; did you mean 'self_collision_pairs'\?",
        ),
        (
            lambda d: _omx3(d)["frames"][3].update(jiont={"axis": [0, 0, 1], "range": [-1.7, 1.97]}),
            r"arm_types\.omx3\.frames\[3\]: unknown key 'jiont'; did you mean 'joint'\?",
        ),
        (lambda d: d["arms"][1].update(ryp=[0, 0, 1]), r"arms\[1\]: unknown key 'ryp'; did you mean 'rpy'\?"),
        (lambda d: d.update(sat_eps="abc"), r"sat_eps: expected a number, got 'abc'"),
        (lambda d: d.update(sat_eps=-1.0), r"sat_eps: must be > 0, got -1\.0"),
        (lambda d: d.update(sat_eps=0), r"sat_eps: must be > 0, got 0"),
        (lambda d: d.update(sat_eps=float("inf")), r"sat_eps: value must be finite"),
        (lambda d: d.update(sat_eps=[1e-6]), r"sat_eps: expected a number, got \[1e-06\]"),
        (lambda d: d["arms"][0].update(pos=[0, True, 0]), r"arms\[0\]\.pos: expected 3 numbers"),
        (
            lambda d: _omx3(d)["frames"][1].update(rot=[[1, 0, 0], [0, 0, "x"], [0, -1, 0]]),
            r"rot\[1\]: expected 3 numbers",
        ),
    ],
)
def test_unknown_keys_and_bad_numbers_name_the_file_and_place(tmp_path: Path, mutate, message):
    data = _dual_arm_dict()
    mutate(data)
    path = _write(tmp_path, data)
    with pytest.raises(SceneError, match=message) as err:
        load_scene_spec(path)
    assert str(err.value).startswith(f"scene file {path}: ")


def test_unknown_key_in_a_composed_config_dict():
    """cfg.scene as Hydra composes it goes through the same checks."""
    data = _dual_arm_dict()
    data["obstacles"][1]["sizes"] = data["obstacles"][1].pop("size")
    with pytest.raises(SceneError, match=r"scene file run config: obstacles\[1\]: unknown key 'sizes'"):
        parse_scene_spec(data, "run config")


@pytest.mark.parametrize("eps", [1e-12, "1e-6"])
def test_small_and_string_sat_eps_are_numbers(tmp_path: Path, eps):
    """A tiny positive eps is fine; PyYAML reads ``1e-6`` (no dot) as a string, Hydra as a float."""
    data = _dual_arm_dict()
    data["sat_eps"] = eps
    assert load_scene_spec(_write(tmp_path, data)).sat_eps == float(eps)


# --------------------------------------------------------------------------- arm-type files


def test_scene_files_refer_to_one_arm_type_file():
    """No shipped scene writes an arm type out: each takes it from conf/arm_type (a cell may
    narrow its joint ranges, nothing else)."""
    for name in available_scenes():
        raw = _raw(name)
        assert all(set(v) <= {"ranges"} for v in raw.get("arm_types", {}).values()), name
        assert raw["defaults"][-1] == "_self_"
    omx3 = load_scene_spec("dual_arm").arm_types["omx3"]
    assert (
        load_scene_spec("triple_arm").arm_types["omx3"]
        == load_scene_spec("dual_arm_free").arm_types["omx3"]
        == omx3
    )
    omx4 = load_scene_spec("dual_arm_4dof").arm_types["omx4"]
    assert omx4.boxes == omx3.boxes and omx4.dof == omx3.dof + 1


def test_unknown_arm_type_file_is_named(tmp_path: Path):
    data = _raw("dual_arm")
    data["defaults"][0] = {"/arm_type@arm_types.omx3": "omx9"}
    path = _write(tmp_path, data)
    with pytest.raises(
        SceneError,
        match=r"defaults\[0\]: unknown arm type file 'omx9'; expected one of "
        r"\['omx3', 'omx4', 'panda', 'ur5e'\]",
    ) as err:
        load_scene_spec(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize(
    "entry,message",
    [
        ({"/arm_type@omx3": "omx3"}, "unsupported defaults entry"),
        ({"/arm_type": "omx3"}, "unsupported defaults entry"),
        ({"/scene@arm_types.omx3": "dual_arm"}, "unsupported defaults entry"),
        ({"override /arm_type@arm_types.omx3": "omx3"}, "unsupported defaults entry"),
        ({"/arm_type@arm_types.omx3": None}, "unsupported defaults entry"),
        ("omx3", "unsupported defaults entry"),
        ("_self_", "'_self_' is listed twice"),
        ({"/arm_type@arm_types.omx3": "omx4"}, "arm type 'omx3' is listed twice"),
    ],
)
def test_bad_defaults_entry_is_named(tmp_path: Path, entry, message):
    data = _raw("dual_arm")
    data["defaults"].append(entry)
    with pytest.raises(SceneError, match=rf"defaults\[2\]: {message}") as err:
        load_scene_spec(_write(tmp_path, data))
    if "unsupported" in message:
        assert "'/arm_type@arm_types.<name>: <file>'" in str(err.value) and repr(entry) in str(err.value)


def test_defaults_must_be_a_list(tmp_path: Path):
    data = _raw("dual_arm")
    data["defaults"] = {"/arm_type@arm_types.omx3": "omx3"}
    with pytest.raises(SceneError, match=r"defaults: expected a list"):
        load_scene_spec(_write(tmp_path, data))


def _conf_copy(tmp_path: Path, monkeypatch) -> Path:
    conf = tmp_path / "conf"
    shutil.copytree(conf_dir(), conf)
    monkeypatch.setenv("MAMMRL_CONF_DIR", str(conf))
    return conf


def test_error_in_an_arm_type_file_names_that_file(tmp_path: Path, monkeypatch):
    conf = _conf_copy(tmp_path, monkeypatch)
    arm_type = conf / "arm_type" / "omx3.yaml"
    data = yaml.safe_load(arm_type.read_text())
    data["frames"][2]["joint"]["limit"] = data["frames"][2]["joint"].pop("range")
    arm_type.write_text(yaml.safe_dump(data))
    with pytest.raises(SceneError, match=r"frames\[2\]\.joint: unknown key 'limit'") as err:
        load_scene_spec("triple_arm")
    assert str(conf / "scene" / "triple_arm.yaml") in str(err.value)
    assert f"arm_types.omx3 is read from {arm_type}" in str(err.value)


def test_a_bad_joint_range_set_in_the_scene_file_is_blamed_on_it(tmp_path: Path):
    """A scene file that takes omx3 from conf/arm_type and replaces its frames with a bad
    range: the error names the scene file's field, not the untouched arm-type file."""
    data = _raw("dual_arm")
    omx3 = yaml.safe_load((conf_dir() / "arm_type" / "omx3.yaml").read_text())
    frames = omx3["frames"]
    frames[1]["joint"]["range"] = [1.0, -1.0]
    data["arm_types"] = {"omx3": {"frames": frames}}
    path = _write(tmp_path, data)
    with pytest.raises(SceneError) as err:
        load_scene_spec(path)
    message = str(err.value)
    arm_type = conf_dir() / "arm_type" / "omx3.yaml"
    assert message.startswith(f"scene file {path}: arm_types.omx3.frames[1].joint.range: expected low < high")
    assert f"arm_types.omx3 is read from {arm_type}" not in message
    assert f"(arm_types.omx3.frames is set in this scene file, over {arm_type})" in message


def test_an_arm_type_files_bad_field_under_a_scene_override_names_that_file(tmp_path: Path, monkeypatch):
    """The scene file replaces the frames only: a bad box is the arm-type file's."""
    conf = _conf_copy(tmp_path, monkeypatch)
    arm_type = conf / "arm_type" / "omx3.yaml"
    content = yaml.safe_load(arm_type.read_text())
    content["boxes"][0]["size"] = [1, -2, 1]
    arm_type.write_text(yaml.safe_dump(content))
    data = _raw("dual_arm")
    data["arm_types"] = {"omx3": {"frames": content["frames"]}}  # the scene sets the frames only
    path = _write(tmp_path, data)
    with pytest.raises(SceneError, match=r"boxes\[0\]\.size: sizes must be > 0") as err:
        load_scene_spec(path)
    assert f"(arm_types.omx3 is read from {arm_type})" in str(err.value)


def _hydra_scene(name: str):
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return compose("config", overrides=[f"scene={name}"]).scene


@pytest.mark.parametrize("name", available_scenes())
def test_hydra_composes_the_same_scene(name):
    """cfg.scene (Hydra's composition, saved with every run) is the scene load_scene_spec reads."""
    composed = _hydra_scene(name)
    assert "defaults" not in composed
    spec = parse_scene_spec(composed)
    assert spec == load_scene_spec(name)
    assert spec.fingerprint() == load_scene_spec(name).fingerprint()


@pytest.mark.parametrize("order", ["self_last", "self_first", "implicit"])
def test_defaults_merge_like_hydra(tmp_path: Path, monkeypatch, order):
    """The scene's own keys merge over the arm-type file where ``_self_`` comes later (or is left
    out), and under it where ``_self_`` comes first, as in Hydra."""
    conf = _conf_copy(tmp_path, monkeypatch)
    entries = {
        "self_last": [{"/arm_type@arm_types.omx3": "omx3"}, "_self_"],
        "self_first": ["_self_", {"/arm_type@arm_types.omx3": "omx3"}],
        "implicit": [{"/arm_type@arm_types.omx3": "omx3"}],
    }[order]
    data = _raw("dual_arm")
    data["name"] = "custom"
    data["defaults"] = [*entries, {"/arm_type@arm_types.wide": "omx4"}]
    data["arm_types"] = {"omx3": {"self_collision_pairs": [["base", "gripper"]]}}
    data["arms"][1]["type"] = "wide"
    (conf / "scene" / "custom.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    ours = load_scene_spec("custom")
    assert ours == parse_scene_spec(_hydra_scene("custom"))
    assert ours.arm_types["wide"].dof == 4 and [a.type for a in ours.arms] == ["omx3", "wide"]
    expected = 9 if order == "self_first" else 1
    assert len(ours.arm_types["omx3"].self_pairs) == expected


# --------------------------------------------------------------------------- which pairs are checked


def test_checked_pairs_by_name():
    """Self pairs of each arm, every box of one arm x every box of another, arm boxes x obstacles."""
    spec = load_scene_spec("triple_arm")
    omx3 = spec.arm_types["omx3"]
    names = [f"{arm.name}/{b.name}" for arm in spec.arms for b in omx3.boxes] + [
        o.name for o in spec.obstacles
    ]
    got = {frozenset((names[a], names[b])) for a, b in spec.checked_pairs()}
    boxes = {arm.name: [f"{arm.name}/{b.name}" for b in omx3.boxes] for arm in spec.arms}
    expected = {
        frozenset((f"{arm}/{omx3.boxes[i].name}", f"{arm}/{omx3.boxes[j].name}"))
        for arm in boxes
        for i, j in omx3.self_pairs
    }
    expected |= {frozenset((a, b)) for x in boxes for y in boxes if x < y for a in boxes[x] for b in boxes[y]}
    expected |= {frozenset((a, o.name)) for x in boxes for a in boxes[x] for o in spec.obstacles}
    assert got == expected and len(spec.checked_pairs()) == len(expected) == 3 * 9 + 3 * 36 + 18 * 2
    assert spec.box_offsets() == [0, 6, 12, 18]


def test_joint_limits_come_from_the_arm_type_in_joint_order_and_are_not_geometry(tmp_path: Path):
    """omx3 gives 46 rpm and 5 rad/s² per joint; a scene can override one joint, a joint
    without limits gets the conservative defaults, and neither changes the geometry (the
    spec compares equal, the fingerprint is the same)."""
    from mammrl.scene import Scene

    scene = load_scene("dual_arm")
    assert torch.allclose(scene.velocity_limits, torch.full((6,), 46 * 2 * math.pi / 60), atol=1e-3)
    assert torch.equal(scene.acceleration_limits, torch.full((6,), 5.0))
    data = _dual_arm_dict()
    _omx3(data)["frames"][1]["joint"].update(velocity=2.5, acceleration=3.0)
    for key in ("velocity", "acceleration"):
        del _omx3(data)["frames"][2]["joint"][key]
    spec = load_scene_spec(_write(tmp_path, data))
    other = Scene(spec)
    per_arm = [4.817, 2.5, 1.0]  # joint 2 overridden, joint 3 without limits
    assert torch.allclose(other.velocity_limits, torch.tensor(per_arm * 2))
    assert torch.allclose(other.acceleration_limits, torch.tensor([5.0, 3.0, 1.0] * 2))
    assert spec == scene.spec and spec.fingerprint() == scene.spec.fingerprint()


def test_the_configuration_page_lists_every_shipped_scene():
    """docs/configuration.md's ``scene`` row names exactly the scenes under conf/scene."""
    page = (Path(__file__).resolve().parents[2] / "docs" / "configuration.md").read_text()
    row = next(line for line in page.splitlines() if line.startswith("| `scene` |"))
    options = row.split("|")[2]
    assert sorted(re.findall(r"`(\w+)`", options)) == available_scenes()


def test_a_cells_ranges_narrow_the_arm_types_joints():
    """dual_ur5e's file narrows the UR5e's ±2π to the cell's ranges: the scene's joint limits
    are those, the arm type's others untouched, and the geometry the same arm type's."""
    own = load_scene_spec("dual_ur5e")
    ur5e = yaml.safe_load((conf_dir() / "arm_type" / "ur5e.yaml").read_text())
    cell = _raw("dual_ur5e")["arm_types"]["ur5e"]["ranges"]
    frames = own.arm_types["ur5e"].frames
    assert [f.joint.name for f in frames] == [f["joint"]["name"] for f in ur5e["frames"]]
    for frame, raw in zip(frames, ur5e["frames"], strict=True):
        low, high = cell[frame.joint.name]
        assert (frame.joint.low, frame.joint.high) == (low, high)
        assert raw["joint"]["range"][0] <= low < high <= raw["joint"]["range"][1]
        assert frame.joint.velocity == raw["joint"]["velocity"]
        assert frame.pos == tuple(raw["pos"])
    lows = [low for _, low, _ in own.joints()]
    assert lows == [cell[f.joint.name][0] for _ in own.arms for f in frames]


@pytest.mark.parametrize(
    "ranges, match",
    [
        ({"elbow": [-1.0, 1.0]}, r"ranges: unknown joint 'elbow'; expected one of \['shoulder_pan_joint'"),
        ({"elbow_joint": [1.0, -1.0]}, r"ranges\.elbow_joint: expected low < high, got \[1\.0, -1\.0\]"),
        (
            {"elbow_joint": [-4.0, 1.0]},
            r"ranges\.elbow_joint: \[-4\.0, 1\.0\] is not inside the joint's own range \[-3\.1415, 3\.1415\]",
        ),
        ([[-1.0, 1.0]], r"ranges: expected a mapping of joint name -> \[low, high\]"),
    ],
)
def test_bad_cell_ranges_are_refused_with_the_field_named(tmp_path: Path, ranges, match):
    data = _raw("dual_ur5e")
    data["arm_types"]["ur5e"]["ranges"] = ranges
    path = _write(tmp_path, data)
    with pytest.raises(SceneError, match=match) as err:
        load_scene_spec(path)
    assert "arm_types.ur5e.ranges is set in this scene file" in str(err.value)
