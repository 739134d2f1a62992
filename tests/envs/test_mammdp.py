"""The batched MAMMDP: each transition rule on constructed cases, resets, seeding, bad input."""

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from mammrl.envs import EnvConfig, goal_reached, goal_reward, make_env
from tests.conftest import SCENES

HOME = [0.0, -math.pi / 2, math.pi / 2]
BAR_ANGLE = math.atan2(0.18, 0.25)


def q(arm1, arm2=HOME):
    return torch.tensor([list(arm1) + list(arm2)], dtype=torch.float64)


def step(env, action):
    td = TensorDict(
        {"action": torch.as_tensor(action, dtype=env.scene.dtype).reshape(env.num_envs, -1)}, env.batch_size
    )
    return env.step(td)["next"]


def quiet_env(num_envs=1, **kw):
    return make_env("dual_arm", num_envs=num_envs, noise_std=0.0, dtype=torch.float64, **kw)


FAR_GOAL = q([-1.5, -1.2, 1.2], [1.5, -1.2, 1.2])  # both arms turned away


@pytest.mark.parametrize("scene", SCENES)
def test_specs_pass_for_torch_backend(scene):
    check_env_specs(make_env(scene, num_envs=3, seed=1))


def test_defaults_are_the_papers():
    env = make_env("dual_arm", num_envs=2)
    assert env.config == EnvConfig(0.3813, 0.2, 0.002, 5, 100, None)
    assert env.goal_tolerance == pytest.approx(0.2 * 0.3813)


def test_action_is_projected_onto_the_unit_ball():
    env = quiet_env()
    start = q([-0.5, -1.2, 1.2])
    env.reset_to(start, FAR_GOAL)
    out = step(env, [3.0, 4.0, 0, 0, 0, 0])  # norm 5 -> (0.6, 0.8)
    expected = start.clone()
    expected[0, :2] += 0.3813 * torch.tensor([0.6, 0.8], dtype=torch.float64)
    torch.testing.assert_close(out["observation"], expected)
    out = step(env, [0.0, 0.0, 0.5, 0, 0, 0])  # inside the ball: unchanged
    expected[0, 2] += 0.3813 * 0.5
    torch.testing.assert_close(out["observation"], expected)
    assert out["path_length"].item() == pytest.approx(0.3813 * 1.5)


def test_blocked_move_stays_even_when_only_the_middle_collides():
    # alpha 2.1: arm 1 sweeps q1 from -0.5 to 1.6, both ends free, the gripper crosses the bar
    start = q([-0.5] + HOME[1:])
    env = quiet_env(alpha=2.1)
    env.reset_to(start, FAR_GOAL)
    out = step(env, [1.0, 0, 0, 0, 0, 0])
    assert out["blocked"].item() and not out["done"].item()
    torch.testing.assert_close(out["observation"], start)
    assert out["reward"].item() == -1.0 and out["path_length"].item() == 0.0
    # checking only the end point (substeps=1) lets the same move through
    env1 = quiet_env(alpha=2.1, substeps=1)
    env1.reset_to(start, FAR_GOAL)
    out1 = step(env1, [1.0, 0, 0, 0, 0, 0])
    assert not out1["blocked"].item()
    assert out1["observation"][0, 0].item() == pytest.approx(1.6)


def test_exact_check_catches_what_the_substeps_miss():
    start = q([-0.5] + HOME[1:])
    env = quiet_env(alpha=2.1, substeps=1, exact_check_step=0.01)
    env.reset_to(start, FAR_GOAL)
    out = step(env, [1.0, 0, 0, 0, 0, 0])
    assert out["blocked"].item()
    torch.testing.assert_close(out["observation"], start)


def test_leaving_a_limit_is_blocked():
    env = quiet_env()
    high = env.scene.joint_high[0].item()
    start = q([high - 0.1] + HOME[1:])
    env.reset_to(start, FAR_GOAL)
    out = step(env, [1.0, 0, 0, 0, 0, 0])
    assert out["blocked"].item()
    torch.testing.assert_close(out["observation"], start)
    out = step(env, [-1.0, 0, 0, 0, 0, 0])  # moving back inside is fine
    assert not out["blocked"].item()


def test_reaching_the_goal_terminates_with_reward_zero():
    env = quiet_env()
    start = q([0.0, -1.2, 1.2])
    goal = start.clone()
    goal[0, 2] += 0.5  # q3: two steps away
    env.reset_to(start, goal)
    out = step(env, [0, 0, 1.0, 0, 0, 0])  # 0.5 - 0.3813 = 0.1187 left > eta * alpha = 0.0763
    assert out["reward"].item() == -1.0 and not out["done"].item() and not out["success"].item()
    out = step(env, [0, 0, 0.1187 / 0.3813 - 0.1, 0, 0, 0])  # 0.0381 left: inside the tolerance
    assert out["terminated"].item() and out["done"].item() and out["success"].item()
    assert out["reward"].item() == 0.0 and not out["truncated"].item()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_goal_test_and_reward_by_hand(dtype):
    """||q - goal|| against the tolerance, the boundary included: the offsets (0.375, 0.5) have
    the norm sqrt(0.140625 + 0.25) = 0.625 exactly, in float32 as in float64."""
    q = torch.zeros(3, 6, dtype=dtype)
    goal = torch.zeros(3, 6, dtype=dtype)
    goal[0, 1], goal[0, 4] = 0.375, 0.5  # distance 0.625: on the boundary
    goal[1, 0] = 0.7  # distance 0.7: outside
    goal[2, 5] = -0.25  # distance 0.25: inside
    reached = goal_reached(q, goal, 0.625)
    assert reached.tolist() == [True, False, True]
    below = torch.nextafter(torch.tensor(0.625, dtype=dtype), torch.tensor(0.0, dtype=dtype)).item()
    assert goal_reached(q[0], goal[0], below).item() is False  # a tolerance one ulp smaller
    reward = goal_reward(reached, dtype)
    assert reward.dtype == dtype and reward.tolist() == [0.0, -1.0, 0.0]


def test_truncation_after_max_steps():
    env = quiet_env(max_steps=3)
    env.reset_to(q([0.0, -1.2, 1.2]), FAR_GOAL)
    flags = [
        (o["done"].item(), o["truncated"].item(), o["terminated"].item())
        for o in (step(env, [0.0] * 6) for _ in range(3))
    ]
    assert flags == [(False, False, False), (False, False, False), (True, True, False)]


def test_goal_on_the_last_step_is_termination_not_truncation():
    env = quiet_env(max_steps=1)
    start = q([0.0, -1.2, 1.2])
    goal = start.clone()
    goal[0, 0] += 0.3
    env.reset_to(start, goal)
    out = step(env, [0.3 / 0.3813, 0, 0, 0, 0, 0])
    assert out["terminated"].item() and not out["truncated"].item()


def test_noise_has_the_configured_std():
    env = make_env("dual_arm", num_envs=4096, noise_std=0.002, seed=3)
    td = env.reset()
    out = step(env, torch.zeros(4096, 6))
    moved = ~out["blocked"].squeeze(-1)
    delta = (out["observation"] - td["observation"])[moved]
    assert delta.mean().abs() < 2e-4
    assert delta.std().item() == pytest.approx(0.002, rel=0.05)


def test_reset_draws_valid_distinct_queries():
    env = make_env("dual_arm", num_envs=2000, seed=5)
    td = env.reset()
    start, goal = td["observation"], td["desired_goal"]
    assert env.scene.is_valid(start).all() and env.scene.is_valid(goal).all()
    assert (torch.linalg.vector_norm(goal - start, dim=-1) > env.goal_tolerance).all()
    assert torch.equal(td["achieved_goal"], start)
    # the mean straight-line distance of random queries (the reference: about 3.1 rad)
    assert torch.linalg.vector_norm(goal - start, dim=-1).mean().item() == pytest.approx(3.1, abs=0.25)


def test_partial_reset_leaves_other_episodes_untouched():
    env = make_env("dual_arm", num_envs=4, seed=0)
    env.reset()
    out = step(env, torch.full((4, 6), 0.3))
    mask = torch.tensor([[True], [False], [True], [False]])
    td = env.reset(out.clone().set("_reset", mask))  # as a collector does: current state + mask
    keep = ~mask.squeeze(-1)
    for key in ("observation", "desired_goal", "path_length"):
        torch.testing.assert_close(td[key][keep], out[key][keep])
        assert not torch.equal(td[key][~keep], out[key][~keep]) or key == "path_length"
    assert (td["path_length"][~keep] == 0).all()
    assert torch.equal(env._steps, torch.tensor([0, 1, 0, 1]))
    assert env.scene.is_valid(td["observation"]).all()


def test_seed_reproduces_resets_and_noise():
    def run(seed):
        env = make_env("dual_arm", num_envs=16, seed=seed)
        td = env.reset()
        outs = [td["observation"]]
        g = torch.Generator().manual_seed(0)
        for _ in range(5):
            outs.append(step(env, torch.rand(16, 6, generator=g) * 2 - 1)["observation"])
        return torch.stack(outs)

    assert torch.equal(run(7), run(7))
    assert not torch.equal(run(7), run(8))


def test_set_seed_restarts_the_stream():
    env = make_env("dual_arm", num_envs=8, seed=0)
    first = env.reset()["observation"]
    env.set_seed(0)
    assert torch.equal(env.reset()["observation"], first)


def test_finished_episodes_report_success_and_path_length():
    env = quiet_env(num_envs=2)
    start = torch.cat([q([0.0, -1.2, 1.2]), q([-0.5, -1.2, 1.2])])
    goal = start.clone()
    goal[:, 2] += torch.tensor([0.6, 0.2], dtype=torch.float64)
    obs = env.reset_to(start, goal)["observation"]
    finished = {}
    for t in range(2):  # straight at the goal: 0.3813 then 0.2187 for the first, 0.2 for the second
        out = step(env, (goal - obs) / 0.3813)
        obs = out["observation"]
        for i in torch.nonzero(out["done"].squeeze(-1)).flatten().tolist():
            finished.setdefault(i, (t, out["success"][i].item(), out["path_length"][i].item()))
    assert finished[0][:2] == (1, True) and finished[1][:2] == (0, True)
    np.testing.assert_allclose([finished[0][2], finished[1][2]], [0.6, 0.2], atol=1e-9)


def test_bad_actions():
    env = make_env("dual_arm", num_envs=3)
    env.reset()
    with pytest.raises(ValueError, match=r"action must have shape \(3, 6\), got \(3, 5\)"):
        env._step(TensorDict({"action": torch.zeros(3, 5)}, [3]))
    bad = torch.zeros(3, 6)
    bad[1, 2] = float("nan")
    with pytest.raises(ValueError, match=r"action contains NaN or inf \(rows \[1\]"):
        env.step(TensorDict({"action": bad}, [3]))


def test_bad_reset_to_queries():
    env = make_env("dual_arm", num_envs=1)
    free = q([0.0, -1.2, 1.2])
    with pytest.raises(ValueError, match=r"start rows \[0\] are in collision.*arm1/gripper', 'bar'"):
        env.reset_to(q([BAR_ANGLE] + HOME[1:]), free)
    with pytest.raises(ValueError, match=r"goal rows \[0\] are outside the joint limits"):
        env.reset_to(free, q([0.0, -0.5, 1.2]))
    with pytest.raises(ValueError, match=r"within 0.07626 rad of their start"):
        env.reset_to(free, free + 0.01)
    with pytest.raises(ValueError, match=r"expected 1 queries \(num_envs\), got 2"):
        env.reset_to(torch.cat([free, free]), torch.cat([FAR_GOAL, FAR_GOAL]))
    with pytest.raises(ValueError, match=r"start must have shape \(B, 6\) or \(6,\), got \(1, 3\)"):
        env.reset_to(torch.zeros(1, 3), FAR_GOAL)
    with pytest.raises(ValueError, match=r"goal contains NaN"):
        env.reset_to(free, torch.full((1, 6), float("nan")))


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"alpha": -1.0}, r"alpha=-1.0 is invalid; expected a positive number"),
        ({"substeps": 0}, r"substeps=0 is invalid"),
        ({"max_steps": 2.5}, r"max_steps=2.5 is invalid"),
        ({"noise_std": float("nan")}, r"noise_std=nan is invalid"),
        ({"alhpa": 0.3}, r"unknown env option\(s\) \['alhpa'\]; expected some of \[.*'alpha'"),
        ({"backend": "gym"}, r"unknown backend 'gym'; expected one of \['torch', 'dm_control'\]"),
        ({"config": "papr"}, r"unknown env config 'papr'; expected one of \['paper'\]"),
        ({"backend": "dm_control", "num_envs": 4}, r"dm_control backend steps one episode at a time"),
        ({"num_envs": 0}, r"num_envs must be an integer >= 1, got 0"),
    ],
)
def test_bad_make_env_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make_env("dual_arm", **kwargs)


def test_noise_keys_give_each_episode_its_own_stream():
    """reset_to(noise_keys=...): episode i's noise at its step t is draw 2 t of key i's stream
    (checked by hand), the same whatever the other episodes' keys are; a reset drops them."""
    from mammrl.problem.sampling import keyed_normal

    std, alpha = 0.01, 0.3813
    start = torch.cat([q([-0.5, -1.2, 1.2]), q([-0.6, -1.2, 1.2]), q([-0.7, -1.2, 1.2])])
    goal = start.clone()
    goal[:, 0] -= 1.0
    keys = np.array([7, 2**63 + 5, 11], dtype=np.uint64)
    action = torch.zeros(3, 6, dtype=torch.float64)
    action[:, 0] = -0.1
    env = make_env("dual_arm", num_envs=3, noise_std=std, dtype=torch.float64)
    env.reset_to(start, goal, noise_keys=keys)
    x = start.clone()
    for t in range(3):
        x = x + alpha * action + std * torch.from_numpy(keyed_normal(keys, 2 * t, 6))
        out = step(env, action)
        assert not out["blocked"].any()
        torch.testing.assert_close(out["observation"], x, rtol=0, atol=1e-12)
    alone = make_env("dual_arm", num_envs=1, noise_std=std, dtype=torch.float64)
    alone.reset_to(start[1:2], goal[1:2], noise_keys=keys[1:2])
    for _ in range(3):
        one = step(alone, action[1:2])
    torch.testing.assert_close(one["observation"], x[1:2], rtol=0, atol=0)
    env.reset()
    assert env._noise_keys is None  # training's resets draw from the generator again
    with pytest.raises(ValueError, match=r"noise_keys must be uint64 of shape \(3,\), got int64 \(3,\)"):
        env.reset_to(start, goal, noise_keys=np.arange(3))


def test_keyed_normal_draws_are_standard_normal_and_independent_of_the_batch():
    """Counter-based draws: the same key and counter give the same numbers alone or among
    others; over many keys and counters they are standard normal and uncorrelated."""
    from scipy import stats

    from mammrl.problem.sampling import keyed_normal, query_keys, row_keys

    keys = row_keys(np.full(4000, 123, dtype=np.uint64), np.arange(4000))
    draws = keyed_normal(keys, 5, 6)
    np.testing.assert_array_equal(keyed_normal(keys[17:18], 5, 6), draws[17:18])
    np.testing.assert_array_equal(keyed_normal(keys, np.full(4000, 5), 6), draws)
    later = keyed_normal(keys, 6, 6)
    assert stats.kstest(draws.ravel(), "norm").pvalue > 1e-3
    assert abs(np.corrcoef(draws.ravel(), later.ravel())[0, 1]) < 0.03
    assert abs(np.corrcoef(draws[:, 0], draws[:, 1])[0, 1]) < 0.05
    s, g = np.zeros((2, 6)), np.ones((2, 6))
    g[1, 0] = np.nextafter(1.0, 2.0)  # one ulp of one goal: another query, another stream
    k = query_keys(0, s, g)
    assert k[0] != k[1] and query_keys(0, s[:1], g[:1])[0] == k[0] and query_keys(1, s, g)[0] != k[0]
