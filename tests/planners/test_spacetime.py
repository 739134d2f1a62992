"""The baselines among moving obstacles: RRT-Connect in space-time and the static plan timed.

Every returned plan is checked here independently of the planners' own checks: it runs from
the start at t = 0 to the goal, each move takes at least the slowest joint's rest-to-rest time
(recomputed from the limits), and at many instants of every move the configuration of the
rest-to-rest profile is free of the obstacles where they are at that instant."""

import math

import numpy as np
import pytest
import torch

from mammrl.planners.spacetime import SpaceTimePlanner, StaticTimedPlanner
from mammrl.problem.queries import make_query_set
from mammrl.scene import load_scene

NAME = "dual_arm_moving"


@pytest.fixture(scope="module")
def scene():
    return load_scene(NAME)


@pytest.fixture(scope="module")
def queries(scene):
    return make_query_set(scene, 8, seed=3, min_distance=0.0763)


def _shortest(scene, d: np.ndarray) -> float:
    v, a = scene.velocity_limits.numpy(), scene.acceleration_limits.numpy()
    return max(max(2 * math.sqrt(x / aj), 2 * x / vj) for x, vj, aj in zip(np.abs(d), v, a, strict=True))


def _dense_free(scene, path, times, phase, instants: int = 40) -> bool:
    for q0, q1, t0, t1 in zip(path[:-1], path[1:], times[:-1], times[1:], strict=True):
        u = np.linspace(0.0, 1.0, instants)
        share = np.where(u <= 0.5, 2 * u**2, 1 - 2 * (1 - u) ** 2)
        q = q0 + share[:, None] * (q1 - q0)
        t = t0 + u * (t1 - t0)
        rows = torch.as_tensor(scene.obstacles_at(t, np.tile(phase, (len(t), 1))))
        if not bool(scene.is_valid(torch.as_tensor(q), obstacles=rows).all()):
            return False
    return True


def _check_plan(scene, path, times, start, goal, phase):
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    assert times[0] == 0.0 and (np.diff(times) > 0).all()
    for q0, q1, dt in zip(path[:-1], path[1:], np.diff(times), strict=True):
        assert dt >= _shortest(scene, q1 - q0) - 1e-9, "a move faster than the joints allow"
    assert _dense_free(scene, path, times, phase)


def test_space_time_plans_are_timed_and_free_at_every_instant(scene, queries):
    planner = SpaceTimePlanner(scene, time_limit=1.0, horizon=20.0)
    phase = queries.phase.numpy()
    result = planner.plan(queries.start, queries.goal, queries.obstacles, phase=phase)
    assert result.success.sum() >= 4, result.reason
    for i in np.flatnonzero(result.success):
        _check_plan(
            scene,
            result.paths[i],
            result.times[i],
            queries.start[i].numpy(),
            queries.goal[i].numpy(),
            phase[i],
        )
    assert np.isfinite(result.duration[result.success]).all() and not result.collided.any()


def test_the_static_plan_is_free_at_t0_and_fails_where_the_bar_meets_it(scene):
    qs = make_query_set(scene, 24, seed=4, min_distance=0.0763)
    phase = qs.phase.numpy()
    result = StaticTimedPlanner(scene).plan(qs.start, qs.goal, qs.obstacles, phase=phase)
    for i in np.flatnonzero(result.success):
        _check_plan(
            scene, result.paths[i], result.times[i], qs.start[i].numpy(), qs.goal[i].numpy(), phase[i]
        )
    assert result.collided.any(), "the bar must meet some static plans"
    assert not (result.collided & result.success).any()
    assert all("moving obstacle" in r for r, c in zip(result.reason, result.collided, strict=True) if c)


def test_bad_input_is_refused_with_what_is_wrong(scene, queries):
    with pytest.raises(ValueError, match="has no moving obstacle"):
        SpaceTimePlanner(load_scene("dual_arm"))
    with pytest.raises(ValueError, match=r"horizon=-1\.0 is invalid"):
        SpaceTimePlanner(scene, horizon=-1.0)
    with pytest.raises(ValueError, match="planner='prm' is unknown"):
        SpaceTimePlanner(scene, planner="prm")
    with pytest.raises(ValueError, match=r"phase must be finite, of shape \(1,\) or \(8, 1\)"):
        SpaceTimePlanner(scene).plan(queries.start, queries.goal, queries.obstacles, phase=np.zeros((8, 3)))
    with pytest.raises(ValueError, match="phase must be finite"):
        StaticTimedPlanner(scene).plan(queries.start, queries.goal, queries.obstacles, phase=[math.nan])
