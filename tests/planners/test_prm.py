"""PRM on tiny roadmaps: detours around the bar, direct segments, the cache, bad input."""

import math
import os

import numpy as np
import pytest
import torch

from mammrl.envs import Stream, stream_generator
from mammrl.planners import PlanResult, validate_paths
from mammrl.planners.prm import PRMPlanner
from mammrl.problem.sampling import sample_valid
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


def test_cache_key_follows_every_build_parameter_and_the_geometry(scene):
    from mammrl.scene import parse_scene_spec
    from tests.scene.test_spec import _dual_arm_dict

    key = PRMPlanner(scene, cache_dir=None, n_samples=300, k=5).key
    assert PRMPlanner(load_scene("dual_arm"), cache_dir=None, n_samples=300, k=5).key == key
    for changed in ({"n_samples": 301}, {"edge_step": 0.02}, {"k": 6}, {"seed": 1}, {"lazy": True}):
        assert PRMPlanner(scene, cache_dir=None, **{"n_samples": 300, "k": 5, **changed}).key != key
    data = _dual_arm_dict()
    bar = next(o for o in data["obstacles"] if o["name"] != "floor")
    bar["center"][2] += 0.01  # the same scene name, an obstacle 1 cm higher
    moved = load_scene(parse_scene_spec(data, "moved"))
    assert moved.name == scene.name
    assert PRMPlanner(moved, cache_dir=None, n_samples=300, k=5).key != key


@pytest.mark.parametrize("damage", ["garbage", "truncated", "wrong key"])
def test_damaged_cache_file_is_rebuilt(scene, tmp_path, monkeypatch, damage):
    first = PRMPlanner(scene, cache_dir=tmp_path, n_samples=200, k=4)
    nodes = first.roadmap.nodes
    path = next(tmp_path.glob("*.npz"))
    good = path.read_bytes()
    if damage == "garbage":
        path.write_bytes(b"garbage")
    elif damage == "truncated":  # a zip whose central directory is gone
        path.write_bytes(good[: len(good) // 2])
    else:  # a readable file written for other parameters under this name
        with np.load(path) as d:
            np.savez(path, **{**d, "key": "0" * 20})
    rebuilt = PRMPlanner(scene, cache_dir=tmp_path, n_samples=200, k=4)
    np.testing.assert_array_equal(rebuilt.roadmap.nodes, nodes)
    with np.load(path) as d:  # the rebuilt roadmap replaced the damaged file ...
        assert str(d["key"]) == first.key

    def no_build(self):
        raise AssertionError("rebuilt a roadmap that is cached")

    monkeypatch.setattr(PRMPlanner, "build", no_build)  # ... and is what a third planner loads
    np.testing.assert_array_equal(
        PRMPlanner(scene, cache_dir=tmp_path, n_samples=200, k=4).roadmap.nodes, nodes
    )


def _floyd_warshall(w: np.ndarray) -> np.ndarray:
    """All shortest path lengths of a dense weight matrix (inf: no edge)."""
    d = w.copy()
    np.fill_diagonal(d, 0.0)
    for k in range(len(d)):
        d = np.minimum(d, d[:, k : k + 1] + d[k : k + 1, :])
    return d


def test_query_costs_match_floyd_warshall_and_do_not_depend_on_the_batch(scene):
    """Each query alone: the roadmap, its start and goal joined to their k nearest nodes by
    valid segments (brute-force neighbours), the direct segment when valid; all shortest
    paths by Floyd-Warshall. The batched plan must give each query exactly that cost, so a
    query never routes through another query's start or goal."""
    from mammrl.envs import make_query_set

    k = 4
    prm = PRMPlanner(scene, cache_dir=None, n_samples=120, k=k)
    nodes, n = prm.roadmap.nodes, len(prm.roadmap.nodes)
    base = prm.roadmap.graph.toarray()
    base[base == 0] = np.inf
    qs = make_query_set(scene, 24, seed=5, min_distance=0.1)
    s, g = qs.start.double().numpy(), qs.goal.double().numpy()
    batched = prm.plan(s, g)
    expected = []
    for i in range(len(s)):
        w = np.full((n + 2, n + 2), np.inf)
        w[:n, :n] = base
        for end, row in ((s[i], n), (g[i], n + 1)):
            dist = np.linalg.norm(nodes - end, axis=1)
            near = np.argsort(dist)[:k]
            ok = scene.segment_valid(
                torch.as_tensor(np.repeat(end[None], k, 0)), torch.as_tensor(nodes[near]), 0.01
            )
            for j, valid in zip(near, ok.tolist(), strict=True):
                if valid:
                    w[row, j] = w[j, row] = dist[j]
        if scene.segment_valid(torch.as_tensor(s[i]), torch.as_tensor(g[i]), 0.01):
            w[n, n + 1] = w[n + 1, n] = np.linalg.norm(s[i] - g[i])
        expected.append(_floyd_warshall(w)[n, n + 1])
        alone = prm.plan(s[i : i + 1], g[i : i + 1])
        assert alone.cost[0] == pytest.approx(expected[-1], rel=1e-9) or (
            np.isinf(alone.cost[0]) and np.isinf(expected[-1])
        )
    np.testing.assert_allclose(batched.cost, expected, rtol=1e-9)
    routed = [i for i, p in enumerate(batched.paths) if p is not None and len(p) > 2]
    assert len(routed) >= 5, "the queries should include some that go through the roadmap"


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


@pytest.mark.parametrize("k", [10, 25])
def test_lazy_prm_finds_the_checked_roadmaps_paths(k):
    """Lazy PRM on the same nodes and neighbours: the same shortest valid paths as the roadmap
    whose every edge was checked, from a small share of the edge checks."""
    from mammrl.envs import EnvConfig, make_query_set

    scene = load_scene("dual_arm")
    qs = make_query_set(scene, 25, seed=6, min_distance=EnvConfig.from_file().goal_tolerance)
    eager = PRMPlanner(scene, cache_dir=None, n_samples=1500, k=k)
    lazy = PRMPlanner(scene, cache_dir=None, n_samples=1500, k=k, lazy=True)
    a, b = eager.plan(qs.start, qs.goal), lazy.plan(qs.start, qs.goal)
    assert a.success.tolist() == b.success.tolist() and 0.5 < a.success.mean()
    np.testing.assert_allclose(b.cost[b.success], a.cost[a.success], rtol=1e-9)
    assert validate_paths(scene, b.paths, 0.01)[b.success].all()
    checked = lazy.roadmap.status != 0
    assert checked.mean() < 0.3  # most edges never needed
    # every edge it refused is one the checked roadmap left out, every one it passed is in it
    pairs = lazy.roadmap.pairs
    kept = eager.roadmap.graph
    for (i, j), st in zip(pairs[checked], lazy.roadmap.status[checked], strict=True):
        assert (kept[i, j] > 0) == (st == 1)


def test_lazy_prm_with_a_cache_dir_neither_reads_nor_writes_it(scene, prm):
    """A lazy roadmap is built, never cached (its build checks no edge): with the cache that
    holds the checked roadmap of the same parameters it takes the same nodes, but its edges
    start unchecked and are checked as its queries need them; it finds the checked roadmap's
    path and leaves the cache as it was. A second lazy planner starts unchecked again."""
    cache = prm.cache_dir
    prm.roadmap  # noqa: B018 - the checked roadmap, built (or loaded) into the cache
    before = {p.name: p.stat().st_mtime_ns for p in cache.iterdir()}
    assert len(before) == 1
    lazy = PRMPlanner(scene, cache_dir=cache, n_samples=1500, k=10, lazy=True)
    assert lazy.key != prm.key
    rm = lazy.roadmap
    np.testing.assert_array_equal(rm.nodes, prm.roadmap.nodes)
    assert rm.pairs is not None and len(rm.pairs) >= prm.roadmap.num_edges and not rm.status.any()
    ours, theirs = lazy.plan([START], [GOAL]), prm.plan([START], [GOAL])
    assert ours.success.tolist() == theirs.success.tolist() == [True]
    assert ours.cost[0] == pytest.approx(theirs.cost[0], rel=1e-9)
    assert 0 < np.count_nonzero(rm.status) < 0.5 * len(rm.status)
    assert {p.name: p.stat().st_mtime_ns for p in cache.iterdir()} == before
    again = PRMPlanner(scene, cache_dir=cache, n_samples=1500, k=10, lazy=True)
    assert not again.roadmap.status.any()
