"""Path metrics against hand-computed values; the reference planner's shortcutting."""

import math

import numpy as np
import pytest
import torch

from mammrl.planners import path_cost, path_costs, validate_paths
from mammrl.planners.metrics import resample_arc_length, roughness
from mammrl.planners.reference import ReferencePlanner, shortcut
from mammrl.scene import load_scene

HOME = [0.0, -math.pi / 2, math.pi / 2]


def test_path_cost_is_the_sum_of_segment_lengths():
    path = np.array([[0, 0], [3, 4], [3, 0]], dtype=float)
    assert path_cost(path) == 5 + 4


def test_path_costs_are_inf_where_planning_failed():
    paths = [np.array([[0, 0], [3, 4]], dtype=float), None, np.array([[1, 1], [1, 1], [1, 3]], dtype=float)]
    costs = path_costs(paths)
    assert costs.dtype == np.float64
    np.testing.assert_array_equal(costs, [5.0, np.inf, 2.0])
    assert path_costs([]).shape == (0,)


def test_resampling_is_uniform_in_arc_length():
    path = np.array([[0, 0], [1, 0], [1, 3]], dtype=float)  # length 4
    q = resample_arc_length(path, 5)  # every 1.0 along the path
    np.testing.assert_allclose(q, [[0, 0], [1, 0], [1, 1], [1, 2], [1, 3]])
    np.testing.assert_allclose(np.linalg.norm(np.diff(q, axis=0), axis=1), 1.0)


def test_roughness_of_straight_and_bent_paths():
    straight = np.array([[0, 0], [0.5, 0.5], [2, 2]], dtype=float)
    assert roughness(straight) == pytest.approx(0.0, abs=1e-9)
    # an L of total length 2 resampled at 3 points (h = 1/2): corner at the middle point,
    # d2q = (q0 - 2 q1 + q2) / h^2 = ((0,0) - 2 (1,0) + (1,1)) * 4 = (-4, 4): mean of 32
    bent = np.array([[0, 0], [1, 0], [1, 1]], dtype=float)
    assert roughness(bent, n=3) == pytest.approx(32.0)
    # the same L with extra collinear waypoints has the same roughness
    dense = np.array([[0, 0], [0.3, 0], [1, 0], [1, 0.6], [1, 1]], dtype=float)
    assert roughness(dense, n=3) == pytest.approx(32.0)


def test_metric_input_errors():
    with pytest.raises(ValueError, match=r"path must have shape \(L >= 2, dof\), got \(1, 2\)"):
        roughness(np.zeros((1, 2)))
    with pytest.raises(ValueError, match=r"n must be >= 3, got 2"):
        resample_arc_length(np.zeros((2, 2)), 2)


def test_partial_shortcuts_cut_corners_the_vertex_shortcut_keeps():
    """Around the bar, PRM's path shortcut between vertices still has corners; shortcuts
    between points inside its segments make it shorter, valid, with the same ends, and the
    reference plans a query the same alone and in a batch."""
    from mammrl.envs import make_query_set
    from mammrl.planners import PRMPlanner
    from mammrl.planners.reference import partial_shortcuts

    scene = load_scene("dual_arm")
    start, goal = [-0.5] + HOME[1:] + HOME, [1.6] + HOME[1:] + HOME  # the straight line hits the bar
    path = PRMPlanner(scene, cache_dir=None, n_samples=1500, k=10).plan([start], [goal]).paths[0]
    greedy = shortcut(scene, path, 0.01)
    short = partial_shortcuts(scene, greedy, 0.01)
    assert path_cost(short) < path_cost(greedy) - 1e-3
    np.testing.assert_array_equal(short[[0, -1]], greedy[[0, -1]])
    assert validate_paths(scene, [short], 0.01)[0]
    ref = ReferencePlanner(scene, n_samples=1500, cache_dir=None)
    qs = make_query_set(scene, 40, seed=3, min_distance=0.0763)
    many = ref.plan(qs.start, qs.goal)
    assert many.success.all() and validate_paths(scene, many.paths, 0.01).all()  # as evaluate checks
    both = ref.plan([start, HOME + HOME], [goal, [0.3] + HOME[1:] + HOME])
    alone = ref.plan([start], [goal])
    np.testing.assert_array_equal(both.paths[0], alone.paths[0])


def test_shortcut_removes_needless_waypoints_but_not_the_detour():
    scene = load_scene("dual_arm")
    a = np.array([-1.0] + HOME[1:] + HOME)
    b = np.array([-0.5] + HOME[1:] + HOME)
    zigzag = np.stack([a, a + [0, 0.05, 0, 0, 0, 0], b, b + [0, 0, 0, 0.1, 0, 0]])
    short = shortcut(scene, zigzag, 0.01)
    assert len(short) == 2 and path_cost(short) < path_cost(zigzag)
    np.testing.assert_array_equal(short[0], zigzag[0])
    np.testing.assert_array_equal(short[-1], zigzag[-1])


def test_reference_is_no_longer_than_prm_and_valid(tmp_path):
    scene = load_scene("dual_arm")
    from mammrl.planners.prm import PRMPlanner

    start = [[-0.5] + HOME[1:] + HOME]
    goal = [[1.6] + HOME[1:] + HOME]
    prm = PRMPlanner(scene, cache_dir=tmp_path, n_samples=1500, k=10).plan(start, goal)
    ref = ReferencePlanner(scene, n_samples=1500, cache_dir=tmp_path).plan(start, goal)
    assert prm.success[0] and ref.success[0]
    assert ref.cost[0] <= prm.cost[0] + 1e-9
    assert validate_paths(scene, ref.paths, 0.01)[0]
    straight = float(np.linalg.norm(np.subtract(goal, start)))
    assert ref.cost[0] >= straight
    assert torch.equal(torch.as_tensor(ref.paths[0][0]), torch.as_tensor(start[0], dtype=torch.float64))
