"""One set of tables per scene: the frame tree and the pair table that both checkers use,
against a scene small enough to derive them by hand."""

import math

import numpy as np
import pytest
import torch

from mammrl.scene import load_scene, parse_scene_spec
from tests.conftest import SCENES


def _stick_scene():
    """Two one-joint arms 2 m apart along x, each a fixed base and a 0.2 m link turning about
    z at 0.1 m height; a small cube within reach of arm1's link, and a wide thin shelf 8 cm
    above both links (out of reach, but within a certified check's inflation)."""
    stick = {
        "frames": [{"name": "F0", "pos": [0, 0, 0.1], "joint": {"axis": [0, 0, 1], "range": [-1.5, 1.5]}}],
        "boxes": [
            {"name": "base", "frame": "base", "center": [0, 0, 0.05], "size": [0.04, 0.04, 0.1]},
            {"name": "link", "frame": "F0", "center": [0.12, 0, 0], "size": [0.2, 0.02, 0.02]},
        ],
        "self_collision_pairs": [],
    }
    data = {
        "name": "sticks",
        "arm_types": {"stick": stick},
        "arms": [
            {"name": "a1", "type": "stick", "pos": [0, 0, 0]},
            {"name": "a2", "type": "stick", "pos": [2, 0, 0]},
        ],
        "obstacles": [
            {"name": "cube", "center": [0.15, 0, 0.1], "size": [0.05, 0.05, 0.05]},
            {"name": "shelf", "center": [0, 0, 0.2], "size": [6, 6, 0.02]},
        ],
    }
    return load_scene(parse_scene_spec(data, "inline"), compiled=False)


def test_tables_of_a_small_scene_are_the_ones_derived_by_hand():
    scene = _stick_scene()
    t = scene.tables
    # boxes 0 a1/base, 1 a1/link, 2 a2/base, 3 a2/link, 4 cube, 5 shelf
    assert scene.box_names == ["a1/base", "a1/link", "a2/base", "a2/link", "cube", "shelf"]
    assert [b.static for b in t.box_info] == [True, False, True, False, True, True]
    # no self pairs: the cross-arm pairs, then every arm box against each obstacle
    assert t.pairs == [
        (0, 2),
        (0, 3),
        (1, 2),
        (1, 3),
        (0, 4),
        (0, 5),
        (1, 4),
        (1, 5),
        (2, 4),
        (2, 5),
        (3, 4),
        (3, 5),
    ]
    assert t.static_pairs == [(0, 2), (0, 4), (0, 5), (2, 4), (2, 5)]
    # the links reach 0.22 m from their axes, 1.56 m apart; the shelf is 8 cm above them
    assert t.live_pairs == [(1, 4)]
    assert t.aabb_exact_pairs == []  # the cube contains the link's reach on one axis only (z)
    # a certified check inflates boxes by up to 5 cm: AABBs then grow by up to 2 sqrt(3) 5 cm
    assert 0.08 < 2 * math.sqrt(3) * 0.05
    assert t.certified_pairs == [(1, 4), (1, 5), (3, 5)]
    assert t.base_pairs == [] and t.layout_boxes == []
    # the frame tree: per arm its base frame, then F0 turned by that arm's joint
    tree = t.frames
    assert tree.parent.tolist() == [-1, 0, -1, 2] and tree.joint.tolist() == [-1, 0, -1, 1]
    assert np.array_equal(tree.t, [[0, 0, 0], [0, 0, 0.1], [2, 0, 0], [0, 0, 0.1]])
    assert tree.box_frame.tolist() == [0, 1, 2, 3] and tree.arm_frame == (0, 2)
    assert np.array_equal(t.half, [[0.02, 0.02, 0.05], [0.1, 0.01, 0.01]] * 2 + [[0.025] * 3, [3, 3, 0.01]])
    # the torch kinematics walks that tree: a link's centre turns about its arm's axis
    q = torch.tensor([0.3, -0.7], dtype=torch.float64)
    centres = load_scene(scene.spec, dtype=torch.float64, compiled=False).boxes(q)[0][0]
    for link, (x, angle) in zip((1, 3), ((0.0, 0.3), (2.0, -0.7)), strict=True):
        expected = [x + 0.12 * math.cos(angle), 0.12 * math.sin(angle), 0.1]
        assert torch.allclose(centres[link], torch.tensor(expected, dtype=torch.float64), atol=1e-12)


def test_the_small_scene_collides_only_through_its_live_pair():
    scene = _stick_scene()
    q = torch.tensor([[0.0, 0.0], [1.4, 0.0], [-1.4, 1.4]])  # a1's link in the cube; then clear
    assert scene.in_collision(q).tolist() == [True, False, False]
    assert scene.colliding_pairs(q) == [[("a1/link", "cube")], [], []]
    assert scene.compiled.is_valid(q.double().numpy()).tolist() == [False, True, True]


@pytest.mark.parametrize("name", [*SCENES, "dual_arm_layouts"])
def test_both_checkers_test_the_scenes_one_pair_table(name):
    scene = load_scene(name)
    tables = scene.tables
    fast = scene.compiled
    assert fast.tables is tables and scene.to("cpu").tables is tables  # a move derives nothing again
    assert scene.pairs is tables.pairs and scene.live_pairs is tables.live_pairs
    assert scene.certified_pairs is tables.certified_pairs

    def public(pairs):  # the compiled checker's arrays as public pairs
        return sorted(zip(pairs[0].tolist(), pairs[1].tolist(), strict=True))

    assert public(fast._pairs) == sorted(tables.live_pairs + tables.base_pairs)
    assert public(fast._certified_pairs) == sorted(tables.certified_pairs + tables.base_pairs)
    kernel = scene._kernel
    assert kernel.tables is tables and kernel.kinematics is scene.kinematics

    def kernel_public(p, aabb):  # the torch kernel's lists back in public box numbers
        a, b = (p.aabb_a, p.aabb_b) if aabb else (p.sat_a, p.sat_b)
        return sorted(
            tuple(sorted((kernel.order[i], kernel.order[j])))
            for i, j in zip(a.tolist(), b.tolist(), strict=True)
        )

    assert kernel_public(kernel.exact, True) == sorted(tables.aabb_exact_pairs)
    assert sorted(kernel_public(kernel.exact, False) + kernel_public(kernel.exact, True)) == sorted(
        tables.live_pairs
    )
    assert kernel_public(kernel.certified, True) == []
    assert kernel_public(kernel.certified, False) == sorted(tables.certified_pairs)
    # every culled or static pair is a checked pair, and the static ones are exactly those of
    # two static boxes
    static = {i for i, b in enumerate(tables.box_info) if b.static}
    assert set(tables.live_pairs) <= set(tables.certified_pairs) <= set(tables.pairs)
    assert tables.static_pairs == [p for p in tables.pairs if set(p) <= static]
    assert not set(tables.live_pairs) & set(tables.static_pairs)
