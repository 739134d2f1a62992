"""The dm_control reference backend and the batched torch backend follow the same MDP."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs, step_mdp

from mammrl.envs import make_env, make_query_set
from tests.conftest import SCENES

FIXED = [s for s in SCENES if "layouts" not in s and "moving" not in s]  # dm_control models one fixed cell


@pytest.mark.parametrize("scene", FIXED)
def test_dm_control_specs_pass(scene):
    check_env_specs(make_env(scene, backend="dm_control", seed=0))


def _run(env, start, goal, actions_fn, dtype):
    td = env.reset_to(start, goal)
    rows = []
    for t in range(200):
        obs = td["observation"].reshape(-1)
        action = actions_fn(t, obs.double(), goal.double())
        td.set("action", action.to(dtype).reshape(td["observation"].shape))
        td = env.step(td)
        nxt = td["next"]
        rows.append(
            (
                nxt["observation"].reshape(-1).double(),
                nxt["reward"].item(),
                nxt["terminated"].item(),
                nxt["truncated"].item(),
                nxt["path_length"].item(),
            )
        )
        if nxt["done"].item():
            break
        td = step_mdp(td)
    return rows


@pytest.mark.parametrize("scene,max_steps", [*((s, 100) for s in FIXED), ("dual_arm", 12)])
def test_same_trajectories_rewards_and_terminations(scene, max_steps):
    torch_env = make_env(scene, num_envs=1, noise_std=0.0, dtype=torch.float64, max_steps=max_steps)
    dm_env = make_env(scene, backend="dm_control", noise_std=0.0, max_steps=max_steps)
    queries = make_query_set(torch_env.scene, 8, seed=3, min_distance=torch_env.goal_tolerance)
    gen = torch.Generator().manual_seed(0)
    dof = torch_env.scene.dof
    random_actions = (torch.rand(8, 200, dof, generator=gen, dtype=torch.float64) * 2 - 1) * 1.5

    blocked = terminated = truncated = 0
    for i in range(len(queries)):

        def actions(t, obs, goal, i=i):
            if t < 10:  # random first (norms above 1 exercise the projection), then straight at the goal
                return random_actions[i, t]
            return (goal.reshape(-1) - obs) / torch_env.config.alpha

        a = _run(torch_env, queries.start[i : i + 1], queries.goal[i : i + 1], actions, torch.float64)
        b = _run(dm_env, queries.start[i : i + 1], queries.goal[i : i + 1], actions, torch.float64)
        assert len(a) == len(b)
        for (oa, ra, ta, ua, pa), (ob, rb, tb, ub, pb) in zip(a, b, strict=True):
            np.testing.assert_allclose(oa.numpy(), ob.numpy(), atol=1e-9)
            assert (ra, ta, ua) == (rb, tb, ub)
            assert pa == pytest.approx(pb, abs=1e-9)
        blocked += sum(int(torch.equal(x[0], y[0])) for x, y in zip(a[:-1], a[1:], strict=True))
        terminated += a[-1][2]
        truncated += a[-1][3]
    assert blocked > 0, "no blocked move: the collision rule was not exercised"
    if max_steps == 100:
        assert terminated > 0
    else:
        assert truncated > 0


def test_dm_control_noise_is_seeded():
    def first_steps(seed):
        env = make_env("dual_arm", backend="dm_control", seed=seed)
        td = env.reset()
        out = [td["observation"]]
        for _ in range(3):
            td = step_mdp(env.step(td.set("action", torch.zeros(6, dtype=torch.float64))))
            out.append(td["observation"])
        return torch.stack(out)

    assert torch.equal(first_steps(1), first_steps(1))
    assert not torch.equal(first_steps(1), first_steps(2))


def test_dm_control_reset_to_validates():
    env = make_env("dual_arm", backend="dm_control")
    qs = make_query_set(env.scene, 2, seed=0, min_distance=0.1)
    with pytest.raises(ValueError, match=r"the dm_control backend runs one episode, got 2"):
        env.reset_to(qs.start, qs.goal)
    bad = qs.start[:1].clone()
    bad[0, 1] = 0.0  # q2 = 0 is above its limit of -45 degrees
    with pytest.raises(ValueError, match="start rows \\[0\\] are outside the joint limits"):
        env.reset_to(bad, qs.goal[:1])
    td = env.reset_to(qs.start[0], qs.goal[0])
    torch.testing.assert_close(td["observation"], qs.start[0].double())
    torch.testing.assert_close(td["desired_goal"], qs.goal[0].double())


def test_torch_backend_batches_episodes_independently():
    """One batched env of 8 equals 8 single envs on the same queries and actions (no noise)."""
    batched = make_env("dual_arm", num_envs=8, noise_std=0.0)
    single = make_env("dual_arm", num_envs=1, noise_std=0.0)
    queries = make_query_set(batched.scene, 8, seed=1, min_distance=batched.goal_tolerance)
    actions = torch.rand(5, 8, 6, generator=torch.Generator().manual_seed(2)) * 2 - 1
    batched.reset_to(queries.start, queries.goal)
    outs = [batched.step(TensorDict({"action": a}, [8]))["next"]["observation"] for a in actions]
    for i in range(8):
        single.reset_to(queries.start[i : i + 1], queries.goal[i : i + 1])
        for t, a in enumerate(actions):
            o = single.step(TensorDict({"action": a[i : i + 1]}, [1]))["next"]["observation"]
            torch.testing.assert_close(o[0], outs[t][i])
