"""The learned planner among moving obstacles, with a scripted policy (straight at the goal):
its plans are timed and free at every instant, retiming only shortens them, racing noisy
rollouts only adds answers, and the closed loop executes what the mean's rollout plans."""

import numpy as np
import pytest
import torch

from mammrl.envs import EnvConfig
from mammrl.evaluation.moving import closed_loop, execute_plans
from mammrl.planners.moving import TimedPolicyPlanner
from mammrl.problem.queries import make_query_set
from mammrl.scene import load_scene
from tests.planners.test_spacetime import _check_plan

CFG = EnvConfig.from_file()


def straight(td):
    """The action toward the goal, as long as the unit ball allows."""
    d = (td["desired_goal"] - td["observation"]) / CFG.alpha
    td["action"] = (d / d.norm(dim=-1, keepdim=True).clamp(min=1.0)).to(td["observation"].dtype)
    return td


def train_tiny_moving_run(run):
    """Train a (tiny) run on the moving bar's scene into ``run``; returns ``run``."""
    from mammrl.training.loop import train
    from tests.training.test_train import config

    overrides = ("scene=dual_arm_moving", "train.max_frames=128", "eval.every_frames=1000000")
    train(config(*overrides, "eval.num_queries=20"), run)
    return run


@pytest.fixture(scope="module")
def scene():
    return load_scene("dual_arm_moving")


@pytest.fixture(scope="module")
def queries(scene):
    return make_query_set(scene, 24, seed=6, min_distance=CFG.goal_tolerance)


@pytest.fixture(scope="module")
def plans(scene, queries):
    phase = queries.phase.numpy()
    out = {}
    for name, kw in {
        "raw": {"retime": False},
        "retimed": {},
        "one": {"attempts": 1, "retime": False},
    }.items():
        planner = TimedPolicyPlanner(straight, scene, CFG, seed=2, **kw)
        out[name] = planner.plan(queries.start, queries.goal, queries.obstacles, phase=phase)
    return out


def test_plans_are_timed_and_free_at_every_instant(scene, queries, plans):
    phase = queries.phase.numpy()
    raw, retimed = plans["raw"], plans["retimed"]
    assert raw.success.mean() >= 0.5
    step_time = TimedPolicyPlanner(straight, scene, CFG).step_time
    for i in np.flatnonzero(raw.success):
        np.testing.assert_allclose(raw.times[i], np.arange(len(raw.paths[i])) * step_time)
        for res in (raw, retimed):
            _check_plan(
                scene, res.paths[i], res.times[i], queries.start[i].numpy(), queries.goal[i].numpy(), phase[i]
            )
    assert not execute_plans(scene, retimed, phase, queries.obstacles.numpy()).any()


def test_retiming_only_shortens_and_racing_only_adds(plans):
    raw, retimed, one = plans["raw"], plans["retimed"], plans["one"]
    np.testing.assert_array_equal(retimed.success, raw.success)
    assert (retimed.duration[raw.success] <= raw.duration[raw.success]).all()
    assert retimed.duration[raw.success].mean() < 0.7 * raw.duration[raw.success].mean()
    assert not (one.success & ~raw.success).any()  # the mean's rollout is one of the racers


def test_the_closed_loop_executes_what_the_means_rollout_plans(scene, queries, plans):
    planner = TimedPolicyPlanner(straight, scene, CFG, seed=2, attempts=1, retime=False)
    phase = queries.phase.numpy()
    loop = closed_loop(planner, queries.start, queries.goal, phase, queries.obstacles)
    np.testing.assert_array_equal(loop.reached, plans["one"].success)
    assert not (loop.reached & loop.contact).any()
    np.testing.assert_allclose(loop.duration[loop.reached], plans["one"].duration[loop.reached])
    shifted = loop_at = closed_loop(planner, queries.start, queries.goal, phase + 1.7, queries.obstacles)
    assert (shifted.reached != loop.reached).any() or loop_at.contact.any()  # another world, other runs


def test_bad_input_is_refused(scene):
    with pytest.raises(ValueError, match="has no moving obstacle"):
        TimedPolicyPlanner(straight, load_scene("dual_arm"), CFG)
    with pytest.raises(ValueError, match="attempts must be an integer >= 1, got 0"):
        TimedPolicyPlanner(straight, scene, CFG, attempts=0)
    q = torch.zeros(1, scene.dof)
    with pytest.raises(ValueError, match="phase must be finite"):
        TimedPolicyPlanner(straight, scene, CFG).plan(q, q + 0.5, phase=np.zeros((1, 4)))


def test_the_static_planner_refuses_a_moving_scene(scene):
    from mammrl.planners import PolicyPlanner

    with pytest.raises(ValueError, match="has moving obstacles: plan it in time with"):
        PolicyPlanner(straight, scene, CFG)


def test_a_query_plans_the_same_whatever_came_before(scene, queries):
    planner = TimedPolicyPlanner(straight, scene, CFG, seed=2)
    phase = queries.phase.numpy()
    first = planner.plan(queries.start[:3], queries.goal[:3], queries.obstacles[:3], phase=phase[:3])
    planner.plan(queries.start[3:6], queries.goal[3:6], queries.obstacles[3:6], phase=phase[3:6])
    again = planner.plan(queries.start[:3], queries.goal[:3], queries.obstacles[:3], phase=phase[:3])
    for a, b in zip(first.paths, again.paths, strict=True):
        assert (a is None and b is None) or np.array_equal(a, b)


def test_replanning_from_the_sensed_world_executes_safely(scene, queries):
    planner = TimedPolicyPlanner(straight, scene, EnvConfig.from_file(max_steps=20), seed=2, attempts=2)
    phase = queries.phase.numpy()[:6] + 2.3  # a world the queries were not drawn for
    once = closed_loop(planner, queries.start[:6], queries.goal[:6], phase, queries.obstacles[:6])
    again = closed_loop(
        planner, queries.start[:6], queries.goal[:6], phase, queries.obstacles[:6], replan=True
    )
    assert again.reached.sum() >= once.reached.sum() >= 3
    assert not (again.reached & again.contact).any() and np.isfinite(again.duration[again.reached]).all()


def test_the_sensed_phases_put_the_obstacles_where_they_are():
    for name in ("dual_arm_moving", "triple_arm_moving"):
        scene = load_scene(name)
        gen = np.random.default_rng(4)
        phase, t = gen.uniform(-7, 7, (30, 1)), gen.uniform(0, 20, 30)
        rows, velocity = scene.obstacles_at(t, phase), scene.layouts.velocities(t, phase).numpy()
        sensed = scene.layouts.sensed_phases(rows, velocity)
        np.testing.assert_allclose(scene.obstacles_at(0.0, sensed), rows, atol=1e-12)
        np.testing.assert_allclose(scene.layouts.velocities(0.0, sensed).numpy(), velocity, atol=1e-12)
