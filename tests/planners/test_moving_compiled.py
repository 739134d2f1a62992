"""The timed planner's compiled race (``rollout="compiled"``) against the TorchRL environment's
race (``rollout="env"``): the same plans, times and failures, noise on and off, retimed or
raw, on the moving bar (a sine) and the circling post, and a query's plan whatever its batch."""

import numpy as np
import pytest

from mammrl.envs import EnvConfig
from mammrl.planners.moving import TimedPolicyPlanner
from mammrl.problem.queries import make_query_set
from mammrl.scene import Scene, load_scene
from mammrl.scene.spacetime import moving_segments_valid
from tests.planners.test_policy import straight_mlp_actor


def _planners(scene, noise_std, **options):
    cfg = EnvConfig.from_file(noise_std=noise_std)
    actor = straight_mlp_actor(scene, seed=3)
    compiled = TimedPolicyPlanner(actor, scene, cfg, seed=1, **options)
    assert compiled._kernel() is not None  # the kernel plans, not the environment
    return compiled, TimedPolicyPlanner(actor, scene, cfg, seed=1, rollout="env", **options)


def _same(a, b):
    assert a.success.tolist() == b.success.tolist()
    assert a.collided.tolist() == b.collided.tolist()
    for x, y, tx, ty in zip(a.paths, b.paths, a.times, b.times, strict=True):
        assert (x is None) == (y is None)
        if x is not None:
            assert x.shape == y.shape and np.allclose(x, y, atol=1e-5, rtol=0)
            np.testing.assert_allclose(tx, ty, atol=1e-9)


@pytest.mark.parametrize("name", ["dual_arm_moving", "triple_arm_moving"])
@pytest.mark.parametrize("noise_std,action_noise,retime", [(0.0, 0.5, False), (0.002, 0.3, True)])
def test_the_compiled_race_plans_what_the_environment_plans(name, noise_std, action_noise, retime):
    scene = load_scene(name)
    compiled, env = _planners(scene, noise_std, attempts=6, action_noise=action_noise, retime=retime)
    qs = make_query_set(scene, 30, seed=4, min_distance=compiled.env_config.goal_tolerance)
    phase = qs.phase.numpy()
    got = compiled.plan(qs.start, qs.goal, qs.obstacles, phase=phase)
    _same(got, env.plan(qs.start, qs.goal, qs.obstacles, phase=phase))
    assert 0 < got.success.mean() < 1  # the obstacles stop some of the straight runs
    one = TimedPolicyPlanner(compiled.actor, scene, compiled.env_config, seed=1, attempts=1, retime=retime)
    alone = one.plan(qs.start, qs.goal, qs.obstacles, phase=phase)
    assert (got.success >= alone.success).all()  # racing sampled attempts only adds answers
    if not retime:  # a winner never arrives later than the mean's own rollout
        for i in np.flatnonzero(alone.success):
            assert len(got.paths[i]) <= len(alone.paths[i])


def test_a_query_gets_the_same_plan_in_any_batch():
    scene = load_scene("dual_arm_moving")
    compiled, _ = _planners(scene, 0.002, attempts=4, action_noise=0.3)
    qs = make_query_set(scene, 12, seed=7, min_distance=compiled.env_config.goal_tolerance)
    phase = qs.phase.numpy()
    whole = compiled.plan(qs.start, qs.goal, qs.obstacles, phase=phase)
    order = np.arange(12)[::-1].copy()
    flipped = compiled.plan(qs.start[order], qs.goal[order], qs.obstacles[order], phase=phase[order])
    for j, i in enumerate(order):
        assert whole.success[i] == flipped.success[j]
        if whole.success[i]:
            assert np.array_equal(whole.paths[i], flipped.paths[j])
            assert np.array_equal(whole.times[i], flipped.times[j])
    i = int(np.flatnonzero(whole.success)[0])
    alone = compiled.plan(
        qs.start[i : i + 1], qs.goal[i : i + 1], qs.obstacles[i : i + 1], phase=phase[i : i + 1]
    )
    assert np.array_equal(alone.paths[0], whole.paths[i])


@pytest.mark.parametrize("name", ["dual_arm_moving", "triple_arm_moving"])
def test_the_compiled_space_time_check_is_the_torch_rule(name):
    """The compiled move check against the same rule on torch (a scene without the compiled
    checker), with the moving rows given where they are at t = 0 (their path is about the file
    centre whatever a layout says) and through one episode's closed form."""
    scene = load_scene(name)
    torch_scene = Scene(scene.spec, compiled=False)
    rng = np.random.default_rng(0)
    n = 300
    low, high = scene.joint_low.double().numpy(), scene.joint_high.double().numpy()
    q0 = rng.uniform(low, high, (n, scene.dof))
    q1 = np.clip(q0 + rng.normal(0, 0.3, q0.shape), low + 1e-3, high - 1e-3)
    t0 = rng.uniform(0, 4, n)
    t1 = t0 + rng.uniform(0.05, 1.5, n)
    phase = rng.uniform(0, 2 * np.pi, (n, scene.layouts.shape[0]))
    now = scene.layouts.at(0.0, phase, None).numpy()
    got = moving_segments_valid(scene, q0, q1, t0, t1, phase, layout=now)
    want = moving_segments_valid(torch_scene, q0, q1, t0, t1, phase, layout=now)
    assert 0.1 < got.mean() < 0.9 and np.array_equal(got, want)
    episode = scene.layouts.episode(phase[0])
    one = moving_segments_valid(scene, q0, q1, t0, t1, episode=episode)
    assert np.array_equal(one, moving_segments_valid(torch_scene, q0, q1, t0, t1, phase[0]))


def test_a_scene_without_the_compiled_checker_plans_in_the_environment():
    scene = load_scene("dual_arm_moving")
    cfg = EnvConfig.from_file()
    planner = TimedPolicyPlanner(straight_mlp_actor(scene), Scene(scene.spec, compiled=False), cfg)
    assert planner._kernel() is None
    with pytest.raises(ValueError, match="rollout must be 'compiled' or 'env', got 'fast'"):
        TimedPolicyPlanner(straight_mlp_actor(scene), scene, cfg, rollout="fast")
