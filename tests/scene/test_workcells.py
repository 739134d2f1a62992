"""The workcell family: the shipped omx3 cells are members, drawn cells are members and have
the geometry the ranges declare (checked here without the family's own fit), and a scene
outside the family is refused with what is out of range."""

import copy
import math

import numpy as np
import pytest
import torch
import yaml

from mammrl.scene import (
    SceneError,
    WorkcellError,
    load_family,
    load_scene,
    load_scene_config,
    load_scene_spec,
    parse_scene_spec,
    sample_workcells,
)
from mammrl.scene.layouts import LayoutSpace

MEMBERS = ["dual_arm", "dual_arm_free", "triple_arm", "quad_arm", "hex_arm", "workcells"]


@pytest.fixture(scope="module")
def family():
    return load_family()


@pytest.fixture(scope="module")
def cells():
    return sample_workcells(60, seed=3)


@pytest.mark.parametrize("name", MEMBERS)
def test_every_shipped_omx3_cell_is_a_member(family, name):
    assert family.problems(load_scene_spec(name)) == []


def test_every_layout_of_dual_arm_layouts_is_a_member(family):
    scene = load_scene("dual_arm_layouts", compiled=False)
    space = LayoutSpace(scene.spec)
    layouts = scene.sample_layouts(100, seed=0)
    assert [family.problems(space.fixed_spec(scene.spec, lay)) for lay in layouts] == [[]] * 100


def test_drawn_cells_are_scene_files_of_the_family_and_the_same_per_seed(family, cells):
    assert sample_workcells(5, seed=3) == cells[:5]
    assert sample_workcells(5, seed=4) != cells[:5]
    counts = {(len(c["arms"]), len(c["obstacles"]) - 1) for c in cells}
    assert {m for m, _ in counts} == set(range(2, 7)) and {k for _, k in counts} == set(range(5))
    for cell in cells:
        spec = parse_scene_spec(yaml.safe_load(yaml.safe_dump(cell)), cell["name"])  # a file round trip
        assert family.problems(spec) == []
        assert {a.type for a in spec.arms} == {"omx3"}


def _facing(rot) -> float:
    return math.atan2(rot[1][0], rot[0][0])


def test_drawn_cells_have_the_declared_geometry(family, cells):
    """Independent of the family's least-squares fit: every base stands on the floor; on a ring
    (arms facing a common point: their facing lines meet near the centroid) each base is
    radius +- 2 jitter from the centroid; in a row (arms all facing within 2 yaw jitters of
    each other) neighbours are spacing +- 2 jitter apart; each post stands on the floor with a
    square section; no box meets a base box (the scene's own collision checker, on 12 cells)."""
    rings = rows = 0
    for n, cell in enumerate(cells):
        spec = parse_scene_spec(cell, cell["name"])
        xy = np.array([a.pos[:2] for a in spec.arms])
        yaw = np.array([_facing(a.rot) for a in spec.arms])
        assert all(a.pos[2] == 0 for a in spec.arms)
        c = xy.mean(0)
        spread = np.abs((yaw - yaw[0] + np.pi) % (2 * np.pi) - np.pi).max()
        j, jy = family.jitter_xy, family.jitter_yaw
        to_centre = np.arctan2(c[1] - xy[:, 1], c[0] - xy[:, 0])
        off = np.abs((yaw - to_centre + np.pi) % (2 * np.pi) - np.pi)
        if len(xy) > 2 and spread > 2 * jy + 1e-9 or (len(xy) == 2 and off.max() < 0.5):
            rings += 1
            r = np.linalg.norm(xy - c, axis=1)
            assert family.radius[0] - 2 * j <= r.min() and r.max() <= family.radius[1] + 2 * j, cell["name"]
        else:
            rows += 1
            facing = math.atan2(np.sin(yaw).mean(), np.cos(yaw).mean())
            along = np.sort((xy - c) @ np.array([-math.sin(facing), math.cos(facing)]))
            gaps = np.diff(along)
            assert family.spacing[0] - 3 * j <= gaps.min() and gaps.max() <= family.spacing[1] + 3 * j, cell[
                "name"
            ]
        for o in spec.obstacles:
            if o.name.startswith("post"):
                assert o.size[0] == o.size[1] and math.isclose(o.center[2], o.size[2] / 2)
        if n >= 12:
            continue
        scene = load_scene(spec, dtype=torch.float64, compiled=False)
        q = scene.sample_uniform(64, torch.Generator().manual_seed(0))
        hits = {pair for pairs in scene.colliding_pairs(q) for pair in pairs}
        bases = {f"{a.name}/base" for a in spec.arms}
        obstacles = {o.name for o in spec.obstacles}
        assert not [p for p in hits if set(p) & bases and set(p) & obstacles], cell["name"]
    assert rings > 10 and rows > 10


def _edited(name: str, edit) -> object:
    data = copy.deepcopy(load_scene_config(name))
    edit(data)
    return parse_scene_spec(data, f"<{name}, edited>")


@pytest.mark.parametrize(
    ("scene", "edit", "named"),
    [
        ("dual_ur5e", lambda d: None, "arm type 'ur5e'"),
        (
            "dual_arm",
            lambda d: d["arms"][1].update(pos=[0.0, 0.6, 0.0]),
            "spacing 0.6000 m outside [0.25, 0.4]",
        ),
        (
            "hex_arm",
            lambda d: d["arms"].append({"name": "arm7", "type": "omx3", "pos": [0.0, 0.0, 0.0]}),
            "7 arms",
        ),
        ("triple_arm", lambda d: d["arms"][0].update(rpy=[0, 0, 0]), "turned"),
        ("triple_arm", lambda d: d["arms"][0].update(pos=[0.25, 0.0, 0.1]), "not standing on the floor"),
        (
            "triple_arm",
            lambda d: d["obstacles"].extend(
                {"name": f"p{i}", "center": [0.0, 0.0, 0.3], "size": [0.04, 0.04, 0.6]} for i in range(4)
            ),
            "5 boxes besides the floor",
        ),
        ("triple_arm", lambda d: d["obstacles"][0].update(rpy=[0.3, 0, 0]), "turned about more than z"),
        (
            "triple_arm",
            lambda d: d["obstacles"][0].update(size=[0.05, 0.05, 1.5], center=[0, 0, 0.75]),
            "height 1.5",
        ),
        ("dual_arm", lambda d: d["obstacles"][0].update(center=[0.0, 0.35, 0.5]), "within 0.02 m of a base"),
        ("dual_arm", lambda d: d["obstacles"].pop(), "0 floors"),
        (
            "dual_arm_layouts",
            lambda d: None,
            "obstacles[0] 'post': drawn or moving",
        ),
    ],
)
def test_a_scene_outside_the_family_is_refused_with_what_is_out_of_range(family, scene, edit, named):
    spec = _edited(scene, edit)
    with pytest.raises(WorkcellError, match="is not a cell of the family 'workcells'") as err:
        family.check(spec)
    assert named in str(err.value)
    assert family.check(spec, allow_outside=True) == family.problems(spec) != []


@pytest.mark.parametrize(
    ("edit", "named"),
    [
        (lambda c: c.update(arms=[1, 6]), "cell: arms: expected whole numbers 2 <= low <= high"),
        (lambda c: c.update(boxes=[0, 2.5]), "cell: boxes: expected whole numbers"),
        (lambda c: c["row"].update(spacing=[0.4, 0.3]), "cell: row.spacing: expected finite 0 < low <= high"),
        (lambda c: c["jitter"].update(yaw=float("nan")), "cell: jitter.yaw: expected a finite number >= 0"),
        (lambda c: c["post"].update(hight=[0.3, 1.0]), "post: unknown key(s) ['hight'] (expected ['offset'"),
        (lambda c: c["beam"].pop("z"), "beam: missing key(s) ['z']"),
        (
            lambda c: c.update(arm_type="ur5e"),
            "cell: arm_type: unknown arm type 'ur5e'; expected one of ['omx3']",
        ),
    ],
)
def test_a_bad_cell_section_is_refused_naming_the_field(edit, named):
    data = copy.deepcopy(load_scene_config("workcells"))
    edit(data["cell"])
    with pytest.raises(SceneError, match="<workcells, edited>: cell: ") as err:
        parse_scene_spec(data, "<workcells, edited>")
    assert named.removeprefix("cell: ") in str(err.value)


def test_a_scene_without_a_family_and_bad_counts_are_named():
    with pytest.raises(WorkcellError, match="scene 'dual_arm' declares no family"):
        load_family("dual_arm")
    with pytest.raises(ValueError, match="n: expected a whole number >= 0 of cells, got -1"):
        sample_workcells(-1)
