"""The timed MDP among moving obstacles: each step lasts the step time, a move is taken exactly
when it is free at every instant of its step, the observation is the world at the episode's
time, an arm that cannot dodge is hit and its episode ends with the return of never arriving."""

import math

import numpy as np
import pytest
import torch

from mammrl.envs import make_env
from mammrl.envs.mammdp import TIMED_CHECK_STEP
from mammrl.envs.transition import hit_reward
from mammrl.problem.queries import QuerySet, make_query_set
from mammrl.scene.spacetime import moving_segments_valid, step_duration

NAME = "dual_arm_moving"


@pytest.fixture(scope="module")
def env():
    return make_env(NAME, num_envs=32, seed=5, noise_std=0.0)


def test_a_step_lasts_the_slowest_joints_rest_to_rest_time(env):
    scene, cfg = env.scene, env.config
    want = max(
        step_duration(cfg.alpha, v, a)
        for v, a in zip(scene.velocity_limits.tolist(), scene.acceleration_limits.tolist(), strict=True)
    )
    assert env.step_time == pytest.approx(want)  # noise 0: alpha itself
    assert make_env(NAME, num_envs=1).step_time > want  # with the paper's noise, a little more


def test_a_move_is_taken_exactly_when_it_is_free_at_every_instant(env):
    td = env.reset()
    phase = env._phase.clone()
    gen = torch.Generator().manual_seed(1)
    moved = blocked = 0
    for k in range(6):
        q, t = td["observation"].double(), td["time"].reshape(-1).double()
        np.testing.assert_allclose(t.numpy(), k * env.step_time, rtol=1e-6)
        now = env.scene.obstacles_at(t.numpy(), phase.numpy())
        np.testing.assert_allclose(td["obstacles"].numpy(), now, atol=1e-6)
        vel = env.scene.layouts.velocities(t.numpy(), phase.numpy()).numpy()
        np.testing.assert_allclose(td["obstacle_velocity"].numpy(), vel, atol=1e-6)
        action = torch.rand(q.shape, generator=gen) * 2 - 1
        td["action"] = action.float()
        out = env.step(td)["next"]
        a = action / torch.linalg.vector_norm(action, dim=-1, keepdim=True).clamp(min=1.0)
        q_hat = (q + env.config.alpha * a.double()).numpy()
        inside = ((q_hat > env.scene.joint_low.numpy()) & (q_hat < env.scene.joint_high.numpy())).all(-1)
        free = moving_segments_valid(
            env.scene, q.numpy(), q_hat, t.numpy(), t.numpy() + env.step_time, phase.numpy(), TIMED_CHECK_STEP
        )
        ok = inside & free
        live = ~td["done"].reshape(-1).numpy()
        for i in np.flatnonzero(live):
            want = q_hat[i] if ok[i] else q[i].numpy()
            np.testing.assert_allclose(out["observation"][i].double().numpy(), want, atol=1e-5)
            assert bool(out["blocked"][i]) == (not ok[i])
        moved += int((ok & live).sum())
        blocked += int((~ok & live).sum())
        td = out
    assert moved and blocked


def _a_query_about_to_be_hit(scene, gen):
    """A configuration free at t = 0 that the bar sweeps into within the first step, with its
    phase, found by search; and a goal far away."""
    step = 0.5609
    for _ in range(20000):
        q = gen.uniform(scene.joint_low.numpy(), scene.joint_high.numpy(), scene.dof)
        phase = gen.uniform(0, 2 * math.pi, 1)
        t = np.linspace(0, step, 12)
        rows = scene.obstacles_at(t, np.tile(phase, (len(t), 1)))
        free = scene.is_valid(
            torch.as_tensor(np.tile(q, (len(t), 1))), obstacles=torch.as_tensor(rows)
        ).numpy()
        if free[0] and not free[len(t) // 2]:
            return q, phase
    raise AssertionError("no configuration found that the bar sweeps into")


def test_an_arm_standing_in_the_bars_way_is_hit_and_its_episode_ends():
    env = make_env(NAME, num_envs=1, seed=0, noise_std=0.0)
    gen = np.random.default_rng(2)
    q, phase = _a_query_about_to_be_hit(env.scene, gen)
    now = torch.as_tensor(env.scene.obstacles_at(0.0, phase[None]))
    while True:  # a goal free at t = 0, away from the start
        far = gen.uniform(env.scene.joint_low.numpy(), env.scene.joint_high.numpy(), env.dof)
        if np.linalg.norm(far - q) > 1.0 and bool(
            env.scene.is_valid(torch.as_tensor(far[None]), obstacles=now)
        ):
            break
    td = env.reset_to(q[None], far[None], phase=phase[None])
    td["action"] = torch.zeros(1, env.dof)  # stand still: the bar comes
    out = env.step(td)["next"]
    assert bool(out["collided"]) and bool(out["terminated"]) and bool(out["done"])
    assert not bool(out["success"]) and not bool(out["truncated"])
    assert out["reward"].item() == hit_reward(torch.tensor(1), env.config.max_steps).item() == -100.0


def test_hit_reward_is_the_return_of_never_arriving():
    steps = torch.tensor([1, 50, 100])
    torch.testing.assert_close(hit_reward(steps, 100), torch.tensor([-100.0, -51.0, -1.0]))


def test_query_sets_carry_the_phases_and_files_need_them(tmp_path, env):
    qs = make_query_set(env.scene, 20, seed=4, min_distance=env.goal_tolerance)
    assert qs.phase.shape == (20, 1) and len(set(qs.phase[:, 0].tolist())) == 20
    np.testing.assert_allclose(qs.obstacles.numpy(), env.scene.obstacles_at(0.0, qs.phase.numpy()))
    back = QuerySet.load(qs.save(tmp_path / "q.npz"), env.scene)
    torch.testing.assert_close(back.phase, qs.phase)
    np.savez(
        tmp_path / "bare.npz", start=qs.start.numpy(), goal=qs.goal.numpy(), obstacles=qs.obstacles.numpy()
    )
    with pytest.raises(ValueError, match="no 'phase' array"):
        QuerySet.load(tmp_path / "bare.npz", env.scene)


def test_bad_phases_are_refused_with_what_is_wrong(env):
    qs = make_query_set(env.scene, 32, seed=4, min_distance=env.goal_tolerance)
    with pytest.raises(
        ValueError, match=r"phase must be finite, of shape \(1,\) or \(32, 1\), got \(32, 2\)"
    ):
        env.reset_to(qs.start, qs.goal, phase=np.zeros((32, 2)))
    with pytest.raises(ValueError, match="NaN or inf"):
        env.reset_to(qs.start, qs.goal, phase=np.full(1, np.nan))
    static = make_env("dual_arm", num_envs=1)
    with pytest.raises(ValueError, match="takes no phase"):
        static.reset_to(qs.start[:1], qs.goal[:1], phase=[0.0])
