"""The MDP on a scene with randomised obstacles: a layout per episode, in the observation and in
every transition's collision check; HER and the networks carry it along."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from mammrl.agents import HERConfig, HindsightReplay
from mammrl.agents.networks import NetworkConfig, make_stochastic_actor
from mammrl.envs import QuerySet, make_env, make_query_set

NAME = "dual_arm_layouts"


@pytest.fixture(scope="module")
def env():
    return make_env(NAME, num_envs=16, seed=3, noise_std=0.0)


def test_each_episode_draws_its_layout_and_a_query_valid_in_it(env):
    td = env.reset()
    lay = td["obstacles"]
    assert lay.shape == (16, 2, 9)
    assert len({tuple(row.flatten().tolist()) for row in lay}) == 16  # one layout per episode
    _, outside = env.scene.layouts.check(lay)
    assert not outside.any()
    for i in range(16):
        fixed = env.scene.with_obstacles(lay[i])
        assert bool(fixed.is_valid(td["observation"][i])) and bool(fixed.is_valid(td["desired_goal"][i]))


def test_a_move_is_refused_exactly_when_its_rows_layout_blocks_it(env):
    """The transition against the MDP's rule, per row in that row's own fixed scene: the move's
    substep points valid -> q' = q + alpha a, else q stays. Each distinct layout's fixed scene
    is built once (an episode keeps its layout, so most rows repeat one)."""
    td = env.reset()
    gen = torch.Generator().manual_seed(0)
    blocked_any = moved_any = False
    scenes: dict[tuple[float, ...], object] = {}
    for _ in range(6):
        q, lay = td["observation"].clone(), td["obstacles"].clone()
        action = torch.rand(q.shape, generator=gen) * 2 - 1
        td["action"] = action
        out = env.step(td)["next"]
        a = action / torch.linalg.vector_norm(action, dim=-1, keepdim=True).clamp(min=1.0)
        q_hat = q + env.config.alpha * a
        fractions = torch.arange(1, env.config.substeps + 1) / env.config.substeps
        for i in range(16):
            key = tuple(lay[i].flatten().tolist())
            if key not in scenes:
                scenes[key] = env.scene.with_obstacles(lay[i])
            fixed = scenes[key]
            points = q[i] + fractions[:, None] * (q_hat[i] - q[i])
            ok = bool(fixed.is_valid(points).all())
            expected = q_hat[i] if ok else q[i]
            torch.testing.assert_close(out["observation"][i], expected)
            assert bool(out["blocked"][i]) == (not ok)
            blocked_any |= not ok
            moved_any |= ok
        assert torch.equal(out["obstacles"], lay)  # an episode keeps its layout
        td = out.clone()
        if out["done"].any():
            td = env.reset(td.set("_reset", out["done"].clone()))
    assert blocked_any and moved_any


def test_reset_to_takes_layouts_and_refuses_bad_ones(env):
    qs = make_query_set(env.scene, 16, seed=1, min_distance=env.goal_tolerance, per_layout=8)
    assert qs.obstacles.shape == (16, 2, 9) and torch.equal(qs.obstacles[0], qs.obstacles[7])
    assert not torch.equal(qs.obstacles[0], qs.obstacles[8])
    td = env.reset_to(qs.start, qs.goal, obstacles=qs.obstacles)
    torch.testing.assert_close(td["obstacles"], qs.obstacles.float())
    bad = qs.obstacles.clone()
    bad[5, 1, 2] = 0.9  # the beam above its range
    with pytest.raises(ValueError, match=r"rows \[5\].*beam\.z = 0\.9"):
        env.reset_to(qs.start, qs.goal, obstacles=bad)
    with pytest.raises(ValueError, match=r"shape \(2, 9\) or \(B, 2, 9\)"):
        env.reset_to(qs.start, qs.goal, obstacles=torch.zeros(16, 9))


def test_a_start_in_collision_with_its_own_layout_is_an_error_naming_the_row(env):
    qs = make_query_set(env.scene, 16, seed=2, min_distance=env.goal_tolerance)
    lay = qs.obstacles.clone()
    # move row 3's post onto arm 1's upright link: its start collides there
    fixed = env.scene.with_obstacles(lay[3])
    centres, _, _ = fixed.boxes(qs.start[3])
    link = env.scene.box_names.index("arm1/link2")
    lay[3, 0, 0:2] = centres[0, link, 0:2].double()
    with pytest.raises(ValueError, match=r"start rows \[3\] are in collision with their layouts"):
        env.reset_to(qs.start, qs.goal, obstacles=lay, allow_outside=True)


def test_query_files_carry_layouts(env, tmp_path):
    qs = make_query_set(env.scene, 20, seed=4, min_distance=env.goal_tolerance, per_layout=10)
    back = QuerySet.load(qs.save(tmp_path / "q.npz"), env.scene)
    torch.testing.assert_close(back.obstacles, qs.obstacles)
    np.savez(
        tmp_path / "short.npz",
        start=qs.start.numpy(),
        goal=qs.goal.numpy(),
        obstacles=qs.obstacles[:5].numpy(),
    )
    with pytest.raises(ValueError, match=r"one layout per query, shape \(20, 2, 9\)"):
        QuerySet.load(tmp_path / "short.npz", env.scene)
    dual = make_env("dual_arm").scene
    np.savez(
        tmp_path / "dual.npz", start=qs.start.numpy(), goal=qs.goal.numpy(), obstacles=qs.obstacles.numpy()
    )
    with pytest.raises(ValueError, match="carries layouts.*'dual_arm' has no randomised obstacles"):
        QuerySet.load(tmp_path / "dual.npz", dual)


def test_her_keeps_each_episodes_layout(env):
    replay = HindsightReplay(
        16, env.config.max_steps, env.goal_tolerance, 100_000, 256, HERConfig("future", 2)
    )
    batch = env.rollout(env.config.max_steps, break_when_any_done=False)  # random actions, (16, T)
    replay.extend(batch)
    sample = replay.sample(256)
    assert torch.equal(sample["obstacles"], sample["next", "obstacles"])
    layouts = {tuple(r.flatten().tolist()) for r in batch[:, 0]["obstacles"]}
    assert {tuple(r.flatten().tolist()) for r in sample["obstacles"]} <= layouts


def test_the_policy_reads_the_layout(env):
    actor = make_stochastic_actor(env.scene, env.config.alpha, NetworkConfig(), env.action_spec)
    td = env.reset()
    a = actor.module[0](td.select("observation", "desired_goal", "obstacles").clone())["loc"]
    other = td.select("observation", "desired_goal", "obstacles").clone()
    other["obstacles"] = torch.from_numpy(env.scene.sample_layouts(16, seed=99)).float()
    b = actor.module[0](other)["loc"]
    assert not torch.allclose(a, b)
    # the input is the drawn parameters scaled to [-1, 1] by their ranges
    net = actor.module[0].module
    x = net.inputs(td["observation"], td["desired_goal"], td["obstacles"])
    layout_part = x[:, -7:]
    assert layout_part.abs().max() <= 1.0 + 1e-5
    space = env.scene.layouts
    post_x = td["obstacles"][:, 0, 0].double()
    np.testing.assert_allclose(layout_part[:, 0].double(), (post_x - 0.25) / 0.10, atol=1e-5)
    assert space.num_features == 7


def test_dm_control_backend_refuses_a_layout_scene():
    with pytest.raises(ValueError, match="one fixed workcell.*with_obstacles"):
        make_env(NAME, backend="dm_control")


def test_plain_tensordict_without_layout_is_refused_by_the_networks(env):
    actor = make_stochastic_actor(env.scene, env.config.alpha, NetworkConfig(), env.action_spec)
    td = TensorDict({"observation": torch.zeros(2, 6), "desired_goal": torch.zeros(2, 6)}, batch_size=[2])
    with pytest.raises(KeyError, match="obstacles"):
        actor(td)
