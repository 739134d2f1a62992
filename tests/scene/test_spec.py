"""The scene files: the default reproduces shared/scene-reference.md; bad files fail clearly."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from mammrl.paths import conf_dir
from mammrl.scene import SceneError, load_scene, load_scene_spec, parse_scene_spec
from tests.conftest import SCENES

RX_M90 = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]


def _dual_arm_dict():
    return yaml.safe_load((conf_dir() / "scene" / "dual_arm.yaml").read_text())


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
    [("dual_arm", 6, 2), ("dual_arm_free", 6, 2), ("dual_arm_4dof", 8, 2), ("triple_arm", 9, 3)],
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


def test_4dof_wrist_range():
    spec = load_scene_spec("dual_arm_4dof")
    wrist = spec.arm_types["omx4"].frames[3].joint
    assert (wrist.low, wrist.high) == (-1.7, 1.97)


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
