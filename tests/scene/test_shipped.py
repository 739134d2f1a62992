"""The scenes the tests run on are the ones the package ships, and the paper's arm types'
self-collision pairs follow the rule docs/scene.md gives for them (the industrial arm types'
follow their published collision models: tests/scene/test_arm_models.py)."""

import itertools

import pytest
import torch

from mammrl.paths import conf_dir
from mammrl.scene import available_scenes, load_scene, load_scene_spec
from mammrl.scene.collision import obb_intersect
from tests.conftest import SCENES
from tests.scene.test_arm_models import MODELS

ARM_TYPES = sorted(p.stem for p in (conf_dir() / "arm_type").glob("*.yaml"))
#: the arm types built from a published collision model: their pairs are the model's
#: (tests/scene/test_arm_models.py); the geometric rule below is for the others
MODELLED = ("panda", "ur5e")


def test_every_arm_type_is_checked_by_one_rule():
    assert set(MODELLED) <= set(ARM_TYPES)
    assert set(MODELLED) == set(MODELS)


def test_every_paper_arm_type_is_in_a_shipped_scene():
    used = {arm.type for name in SCENES for arm in load_scene_spec(name).arms}
    assert set(ARM_TYPES) - set(MODELLED) <= used <= set(ARM_TYPES)


def test_shipped_scenes_are_listed():
    # equal, not a subset: a newly shipped scene must join the tests parametrised over SCENES
    assert sorted(SCENES) == sorted(available_scenes())


def _scene_with(arm_type: str) -> str:
    """The first shipped scene whose first arm is of ``arm_type``."""
    for name in available_scenes():
        spec = load_scene_spec(name)
        if spec.arms[0].type == arm_type:
            return name
    raise AssertionError(f"no shipped scene has an arm of type {arm_type!r} first")


@pytest.mark.parametrize("arm_type", sorted(set(ARM_TYPES) - set(MODELLED)))
def test_self_collision_pairs_are_every_pair_but_those_that_meet_at_a_joint(arm_type):
    """docs/scene.md: within one arm every pair of boxes is checked except the neighbours
    that meet at a joint. Derived here from the geometry alone, not the arm type's list:
    two boxes that meet at a joint (or are fixed to each other) are in contact, or within a
    few millimetres (base and link1: 2 mm), in every configuration within the limits; every
    other pair comes more than 5 mm apart in some configuration, so it must be checked.
    The pairs left out must also be neighbours: on one link or on the two links of a joint."""
    scene = load_scene(_scene_with(arm_type), dtype=torch.float64, compiled=False)
    at = scene.spec.arm_types[arm_type]
    q = scene.sample_uniform(4000, torch.Generator().manual_seed(0))
    centres, rots, half = scene.boxes(q)  # the first arm's boxes come first
    n, m = len(at.boxes), len(q)

    def meet_everywhere(i: int, j: int) -> bool:
        pad = 0.0025  # each box grown by 2.5 mm: boxes within 5 mm of each other meet
        ends = [
            (centres[:, k].T, rots[:, k].permute(1, 2, 0), (half[k] + pad)[:, None].expand(3, m))
            for k in (i, j)
        ]
        return bool(obb_intersect(*ends[0], *ends[1], scene.eps).all())

    derived = {(i, j) for i, j in itertools.combinations(range(n), 2) if not meet_everywhere(i, j)}
    names = [b.name for b in at.boxes]

    def named(pairs):
        return sorted((names[i], names[j]) for i, j in pairs)

    assert named(at.self_pairs) == named(derived)
    chain = ["base"] + [f.name for f in at.frames]  # each frame's parent is the one before it
    depth = {f: k for k, f in enumerate(chain)}
    left_out = set(itertools.combinations(range(n), 2)) - derived
    assert left_out and all(
        abs(depth[at.boxes[i].frame] - depth[at.boxes[j].frame]) <= 1 for i, j in left_out
    )
