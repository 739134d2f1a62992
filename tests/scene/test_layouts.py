"""Layouts: the scene file's ranges, drawing and checking layouts, and per-row collision checks
against fixed scenes and MuJoCo."""

import copy
import math

import numpy as np
import pytest
import torch
import yaml

from mammrl.paths import conf_dir
from mammrl.scene import SceneError, load_scene, parse_scene_spec
from mammrl.scene.layouts import LayoutError, rpy_matrices
from mammrl.scene.reference import MujocoChecker
from mammrl.scene.spec import rpy_matrix
from tests.conftest import REPORT

NAME = "dual_arm_layouts"


@pytest.fixture(scope="module")
def scene():
    return load_scene(NAME)


@pytest.fixture(scope="module")
def torch_scene():
    return load_scene(NAME, compiled=False)


def _raw() -> dict:
    return yaml.safe_load((conf_dir() / "scene" / f"{NAME}.yaml").read_text())


def test_the_distribution_is_the_issues(scene):
    """The post and the beam with the ranges of docs/layouts.md; the floor is fixed."""
    space = scene.layouts
    assert space.names == ["post", "beam"] and space.shape == (2, 9)
    assert space.describe() == [
        "post.x ~ U[0.15, 0.35]",
        "post.y ~ U[0.1, 0.25]",
        "post.sx ~ U[0.03, 0.08]",
        "post.sy = post.sx",
        "post.yaw ~ U[-0.7854, 0.7854]",
        "beam.x ~ U[0.12, 0.38]",
        "beam.z ~ U[0.25, 0.6]",
        "beam.yaw ~ U[-0.5236, 0.5236]",
    ]
    assert space.num_features == 7
    assert scene.layout_boxes == [scene.box_names.index("post"), scene.box_names.index("beam")]


def test_sampled_layouts_follow_the_ranges(scene):
    lay = scene.sample_layouts(5000, seed=3)
    assert lay.shape == (5000, 2, 9) and lay.dtype == np.float64
    post, beam = lay[:, 0], lay[:, 1]
    for values, low, high in (
        (post[:, 0], 0.15, 0.35),
        (post[:, 1], 0.10, 0.25),
        (post[:, 3], 0.03, 0.08),
        (post[:, 8], -math.pi / 4, math.pi / 4),
        (beam[:, 0], 0.12, 0.38),
        (beam[:, 2], 0.25, 0.60),
        (beam[:, 8], -math.pi / 6, math.pi / 6),
    ):
        assert (
            low <= values.min() < low + 0.01 * (high - low)
            and high - 0.01 * (high - low) < values.max() <= high
        )
        assert abs(values.mean() - (low + high) / 2) < 0.02 * (high - low)  # uniform
    assert np.array_equal(post[:, 4], post[:, 3])  # square section
    np.testing.assert_array_equal(post[:, [2, 5, 6, 7]], np.tile([0.5, 1.0, 0.0, 0.0], (5000, 1)))
    np.testing.assert_array_equal(
        beam[:, [1, 3, 4, 5, 6, 7]], np.tile([0.175, 0.04, 0.7, 0.04, 0, 0], (5000, 1))
    )
    assert np.array_equal(scene.sample_layouts(10, seed=3), lay[:10])
    assert not np.array_equal(scene.sample_layouts(10, seed=4), lay[:10])


def test_rpy_matrices_are_the_scene_files_convention():
    rpy = torch.tensor([[0.3, -0.2, 1.1], [0.0, 0.0, -0.7]], dtype=torch.float64)
    for row, mat in zip(rpy, rpy_matrices(rpy), strict=True):
        np.testing.assert_allclose(mat.numpy(), rpy_matrix(*row.tolist()), atol=1e-12)


def test_check_names_the_bad_value(scene):
    space = scene.layouts
    good = scene.sample_layouts(4, seed=0)
    t, outside = space.check(good)
    assert t.shape == (4, 2, 9) and not outside.any()
    bad = good.copy()
    bad[2, 0, 0] = 0.5  # post x beyond 0.35
    with pytest.raises(
        LayoutError, match=r"rows \[2\].*post\.x = 0\.5, expected the declared range \[0\.15, 0\.35\]"
    ):
        space.check(bad)
    _, outside = space.check(bad, allow_outside=True)
    assert outside.tolist() == [False, False, True, False]
    tied = good.copy()
    tied[1, 0, 4] = 0.07  # sy no longer equals sx
    with pytest.raises(LayoutError, match=r"rows \[1\].*post\.sy = 0\.07, expected post\.sx \(tied\)"):
        space.check(tied)
    fixed = good.copy()
    fixed[0, 1, 1] = 0.2  # the beam's y is fixed at 0.175
    with pytest.raises(LayoutError, match=r"beam\.y = 0\.2, expected the fixed value 0\.175"):
        space.check(fixed)
    nan = good.copy()
    nan[3, 1, 2] = np.nan
    with pytest.raises(LayoutError, match=r"layout rows \[3\] contain NaN"):
        space.check(nan, allow_outside=True)
    with pytest.raises(LayoutError, match=r"shape \(2, 9\) or \(B, 2, 9\).*got \(4, 3, 9\)"):
        space.check(np.zeros((4, 3, 9)))
    flat = good.copy()
    flat[0, 0, 3] = 0.0
    with pytest.raises(LayoutError, match=r"rows \[0\] have a box size <= 0"):
        space.check(flat, allow_outside=True)


def test_check_gives_the_same_for_arrays_tensors_and_lists(scene):
    """A well-formed CPU array or tensor is checked in numpy, anything else as tensors: the
    same layouts and flags either way, one layout repeated for a batch."""
    space = scene.layouts
    good = scene.sample_layouts(3, seed=1)
    bad = good.copy()
    bad[1, 0, 0] = 0.5
    for x in (good, bad):
        want, flags = space.check(x.tolist(), allow_outside=True)  # a list: the tensor path
        for same in (x, torch.as_tensor(x)):
            got, got_flags = space.check(same, allow_outside=True)
            assert got.dtype == torch.float64 and torch.equal(got, want)
            assert got_flags.tolist() == flags.tolist()
    one, flags = space.check(good[0], batch=3)
    assert one.shape == (3, 2, 9) and torch.equal(one[2], torch.as_tensor(good[0])) and not flags.any()
    with pytest.raises(LayoutError, match=r"expected one layout or 4 \(one per query\), got 3"):
        space.check(good, batch=4)


def test_a_fixed_scene_takes_no_layout(dual_arm):
    with pytest.raises(LayoutError, match="'dual_arm' has no randomised obstacles"):
        dual_arm.in_collision(torch.zeros(3, 6), obstacles=np.zeros((2, 9)))
    with pytest.raises(LayoutError, match="no randomised obstacles"):
        dual_arm.sample_layouts(3)


@pytest.mark.parametrize(
    "change, message",
    [
        (
            lambda o: o["random"].update(z=[0.6, 0.7]),
            r"obstacles\[0\]\.random\.z: the nominal value 0\.5 lies outside \[0\.6, 0\.7\]",
        ),
        (lambda o: o["random"].update(x=[0.3, 0.2]), r"random\.x.*expected low < high"),
        (lambda o: o["random"].update(size=[0.1, 0.2]), r"unknown parameter 'size'"),
        (lambda o: o["random"].update(sz="sq"), r"'sq' is not a parameter of this obstacle with a range"),
        (lambda o: o["random"].update(sx=[-0.1, 0.08]), r"a size must stay > 0"),
        (lambda o: o.update(rot=[[1, 0, 0], [0, 1, 0], [0, 0, 1]]), r"give either 'rot' or 'rpy'"),
        (lambda o: o.update(random=[1, 2]), r"random: expected a mapping"),
    ],
)
def test_bad_ranges_are_errors_naming_the_field(change, message):
    raw = copy.deepcopy(_raw())
    change(raw["obstacles"][0])
    with pytest.raises(SceneError, match=message):
        parse_scene_spec(raw, "layouts.yaml")


def test_with_obstacles_is_the_fixed_scene_of_a_layout(scene):
    lay = scene.sample_layouts(1, seed=5)[0]
    fixed = scene.with_obstacles(lay)
    assert fixed.layouts is None and fixed.spec.randomised == ()
    q = scene.sample_uniform(4, torch.Generator().manual_seed(0))
    c, r, h = fixed.boxes(q)
    for row, box in enumerate(scene.layout_boxes):
        np.testing.assert_allclose(c[0, box].numpy(), lay[row, :3], atol=1e-6)
        np.testing.assert_allclose(r[0, box].numpy(), rpy_matrix(*lay[row, 6:]), atol=1e-6)
        np.testing.assert_allclose(2 * h[box].numpy(), lay[row, 3:6], atol=1e-6)
    # the scene's own boxes with the layout given per row are the same
    c2, r2, h2 = scene.boxes(q, obstacles=lay)
    torch.testing.assert_close(c2, c)
    torch.testing.assert_close(r2, r)
    torch.testing.assert_close(h2, h.expand(4, -1, -1))
    with pytest.raises(LayoutError, match="with_obstacles takes one layout"):
        scene.with_obstacles(scene.sample_layouts(2))


@pytest.mark.parametrize("which", ["torch", "compiled"])
def test_per_row_checks_equal_each_rows_fixed_scene(scene, torch_scene, which):
    """One layout per row in one call: the same answers as each row's own fixed scene."""
    checker = scene if which == "compiled" else torch_scene
    n = 64
    lay = scene.sample_layouts(n, seed=11)
    gen = torch.Generator().manual_seed(2)
    q = scene.sample_uniform(n, gen)
    q1 = q + 0.3 * torch.randn(q.shape, generator=gen)
    q1 = torch.maximum(torch.minimum(q1, scene.joint_high - 1e-3), scene.joint_low + 1e-3)
    if which == "compiled":
        valid = torch.from_numpy(scene.compiled.is_valid(q.double().numpy(), lay))
    else:
        valid = checker.is_valid(q, obstacles=lay)
    segs = checker.segment_valid(q, q1, 0.01, obstacles=lay)
    hit, seg_ok = [], []
    for i in range(n):
        fixed = torch_scene.with_obstacles(lay[i])
        hit.append(bool(fixed.in_collision(q[i])))
        seg_ok.append(bool(fixed.segment_valid(q[i], q1[i], 0.01)))
    assert valid.tolist() == [not h for h in hit]
    assert segs.tolist() == seg_ok
    assert 0.1 < np.mean(hit) < 0.9 and 0.1 < np.mean(seg_ok) < 0.95  # neither trivial
    # and the layouts matter: the nominal obstacles give other answers
    assert checker.is_valid(q).tolist() != valid.tolist()


def test_per_row_checker_agrees_with_mujoco_on_random_layouts(scene):
    """20 random layouts x 500 configurations: the batched checker with one layout per row
    against MuJoCo on each layout's own model."""
    layouts = scene.sample_layouts(20, seed=21)
    gen = torch.Generator().manual_seed(9)
    q = scene.sample_uniform(20 * 500, gen)
    lay = np.repeat(layouts, 500, axis=0)
    ours = scene.in_collision(q, obstacles=lay).numpy()
    theirs = np.concatenate(
        [
            MujocoChecker(scene.with_obstacles(layouts[k]).spec).in_collision(q[500 * k : 500 * (k + 1)])
            for k in range(20)
        ]
    )
    rate = float(np.mean(ours == theirs))
    REPORT.append(
        f"per-row layouts vs MuJoCo on {NAME}: agreement {rate:.5f} on {len(q):,} configurations over "
        f"20 layouts ({theirs.mean():.3f} in collision)"
    )
    assert rate > 0.9995
    assert 0.2 < theirs.mean() < 0.9


def test_reachable_pairs_cover_every_layout(scene):
    """The pairs culled as unreachable stay apart for the layouts' extreme boxes too: the
    checker with culling equals the every-pair test on random layouts."""
    lay = scene.sample_layouts(400, seed=1)
    q = scene.sample_uniform(400, torch.Generator().manual_seed(4))
    every = [bool(p) for p in scene.colliding_pairs(q, obstacles=lay)]
    assert scene.in_collision(q, obstacles=lay).tolist() == every


def test_a_layout_on_an_arms_base_collides_everywhere(scene, torch_scene):
    """A post over arm 1's base (a fixed box: no kernel pair tests it): every configuration
    collides, in both checkers, and sampling never draws such a layout."""
    lay = scene.sample_layouts(8, seed=2)
    lay[3, 0, 0:2] = (0.0, 0.0)  # post on arm 1's base
    assert scene.layout_blocked(lay).tolist() == [i == 3 for i in range(8)]
    q = scene.sample_uniform(8, torch.Generator().manual_seed(5))
    free_row = (~torch_scene.in_collision(q, obstacles=lay)).tolist()
    assert free_row[3] is False
    assert scene.compiled.is_valid(q.double().numpy(), lay)[3] == False  # noqa: E712
    q1 = q + 0.01
    assert not bool(scene.segment_valid(q[3:4], q1[3:4], 0.01, obstacles=lay[3:4])[0])
    assert not bool(torch_scene.segment_valid(q[3:4], q1[3:4], 0.01, obstacles=lay[3:4])[0])
    pairs = scene.colliding_pairs(q[3], lay[3])[0]
    assert ("arm1/base", "post") in pairs
    assert not scene.layout_blocked(scene.sample_layouts(2000, seed=8)).any()
