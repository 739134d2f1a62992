"""PRM on tiny roadmaps: detours around the bar, direct segments, the cache, bad input."""

import math
import os

import numpy as np
import pytest
import torch

from mammrl.envs import Stream, stream_generator
from mammrl.envs.sampling import sample_valid
from mammrl.planners import PlanResult, validate_paths
from mammrl.planners.prm import PRMPlanner
from mammrl.scene import load_scene

HOME = [0.0, -math.pi / 2, math.pi / 2]
START = [-0.5] + HOME[1:] + HOME
GOAL = [1.6] + HOME[1:] + HOME  # the straight line sweeps arm 1's gripper through the bar


@pytest.fixture(scope="module")
def scene():
    return load_scene("dual_arm")


@pytest.fixture(scope="module")
def prm(scene, tmp_path_factory):
    return PRMPlanner(scene, cache_dir=tmp_path_factory.mktemp("prm"), n_samples=1500, k=10)


def test_prm_goes_around_the_bar(scene, prm):
    assert not scene.segment_valid(torch.tensor(START), torch.tensor(GOAL), 0.01)
    result = prm.plan([START], [GOAL])
    assert result.success[0], result.reason[0]
    path = result.paths[0]
    np.testing.assert_array_equal(path[0], START)
    np.testing.assert_array_equal(path[-1], GOAL)
    assert len(path) > 2 and validate_paths(scene, [path], 0.01)[0]
    straight = float(np.linalg.norm(np.subtract(GOAL, START)))
    assert result.cost[0] > straight


def test_free_straight_line_is_used_directly(prm):
    start = [-0.5] + HOME[1:] + HOME
    goal = [-1.0] + HOME[1:] + [0.3] + HOME[1:]
    result = prm.plan([start], [goal])
    assert result.success[0] and len(result.paths[0]) == 2
    assert result.cost[0] == pytest.approx(float(np.linalg.norm(np.subtract(goal, start))))


def test_roadmap_edges_are_valid_and_symmetric(scene, prm):
    rm = prm.roadmap
    assert len(rm.nodes) == 1500 and scene.is_valid(torch.as_tensor(rm.nodes)).all()
    g = rm.graph.tocoo()
    assert (rm.graph != rm.graph.T).nnz == 0
    sample = np.random.default_rng(0).choice(g.nnz, 300, replace=False)
    a, b = rm.nodes[g.row[sample]], rm.nodes[g.col[sample]]
    assert scene.segment_valid(torch.as_tensor(a), torch.as_tensor(b), 0.01).all()
    np.testing.assert_allclose(g.data[sample], np.linalg.norm(a - b, axis=1))


def test_roadmap_samples_come_from_the_prm_stream_of_its_seed(scene):
    prm = PRMPlanner(scene, cache_dir=None, n_samples=50, k=3, seed=4)
    expected = sample_valid(scene, 50, stream_generator(4, Stream.PRM)).double().numpy()
    np.testing.assert_array_equal(prm.roadmap.nodes, expected)


def test_cache_is_reused_and_rebuilt_on_a_changed_parameter(scene, tmp_path):
    first = PRMPlanner(scene, cache_dir=tmp_path, n_samples=300, k=5)
    rm = first.roadmap
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1
    mtime = os.stat(files[0]).st_mtime_ns
    again = PRMPlanner(scene, cache_dir=tmp_path, n_samples=300, k=5)
    assert again.key == first.key
    np.testing.assert_array_equal(again.roadmap.nodes, rm.nodes)
    assert (
        again.roadmap.build_s == rm.build_s and os.stat(files[0]).st_mtime_ns == mtime
    )  # loaded, not rebuilt
    changed = PRMPlanner(scene, cache_dir=tmp_path, n_samples=300, k=6)
    assert changed.key != first.key
    assert changed.roadmap.num_edges != rm.num_edges
    assert len(list(tmp_path.glob("*.npz"))) == 2
    other_seed = PRMPlanner(scene, cache_dir=tmp_path, n_samples=300, k=5, seed=1)
    assert not np.array_equal(other_seed.roadmap.nodes, rm.nodes)


def test_damaged_cache_file_is_rebuilt(scene, tmp_path):
    first = PRMPlanner(scene, cache_dir=tmp_path, n_samples=200, k=4)
    nodes = first.roadmap.nodes
    path = next(tmp_path.glob("*.npz"))
    path.write_bytes(b"garbage")
    rebuilt = PRMPlanner(scene, cache_dir=tmp_path, n_samples=200, k=4)
    np.testing.assert_array_equal(rebuilt.roadmap.nodes, nodes)


def test_unconnected_query_fails_with_a_reason(scene):
    prm = PRMPlanner(scene, cache_dir=None, n_samples=2, k=1)
    result = prm.plan([START], [GOAL])
    assert not result.success[0] and result.paths[0] is None and np.isinf(result.cost[0])
    assert "not connected" in result.reason[0]


def test_same_result_type_as_the_learned_planner(prm):
    result = prm.plan(np.array([START, START]), np.array([GOAL, GOAL]))
    assert isinstance(result, PlanResult) and result.success.shape == (2,) and len(result.paths) == 2


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"n_samples": 1}, r"n_samples must be an integer >= 2, got 1"),
        ({"k": 0}, r"k must be an integer >= 1"),
        ({"edge_step": 0}, r"edge_step must be > 0"),
        ({"samples": 5}, r"unexpected keyword argument 'samples'"),
    ],
)
def test_bad_parameters(scene, kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
        PRMPlanner(scene, cache_dir=None, **kwargs)


def test_bad_queries(prm):
    bar = [math.atan2(0.18, 0.25)] + HOME[1:] + HOME
    with pytest.raises(ValueError, match=r"plan: start rows \[0\] are in collision"):
        prm.plan([bar], [GOAL])
    with pytest.raises(ValueError, match=r"plan: goal contains NaN"):
        prm.plan([START], [[float("nan")] * 6])
