"""HER provenance on a batched env: every relabelled goal is an achieved goal of its own
trajectory at an allowed step, and its reward and termination follow the MDP's goal test."""

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import RandomPolicy

from mammrl.agents import HERConfig, HindsightReplay
from mammrl.envs import make_env

N, T = 8, 12


def _collect(strategy: str, k: int = 4, frames_per_env: int = 40):
    """Random-policy batches from a batched env whose episodes end at different times;
    the test keeps its own copy of every trajectory to check the buffer against."""
    torch.manual_seed(0)  # the random policy draws from the global generator
    env = make_env("dual_arm", num_envs=N, seed=3, max_steps=T, eta=5.0)  # a wide goal radius: some successes
    her = HindsightReplay(
        N,
        T,
        env.goal_tolerance,
        100_000,
        64,
        HERConfig(strategy, k),
        generator=torch.Generator().manual_seed(0),
    )
    collector = Collector(
        env, RandomPolicy(env.action_spec), frames_per_batch=N * 5, total_frames=N * frames_per_env
    )
    truth = {}  # env row -> list of transitions of its current episode
    episodes = []  # completed trajectories in the order HER numbers them
    for batch in collector:
        for f in range(batch.shape[1]):
            step = batch[:, f]
            done = step["next", "done"].reshape(-1)
            for i in range(N):
                truth.setdefault(i, []).append(step[i])
            ended = torch.nonzero(done).flatten().tolist()
            for i in ended:  # HER flushes the rows of one step in increasing env order
                episodes.append(torch.stack(truth.pop(i)))
        her.extend(batch)
    collector.shutdown()
    return env, her, episodes


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
def test_relabelled_goals_come_from_their_own_trajectory(strategy):
    env, her, episodes = _collect(strategy)
    data = her.buffer[:]
    assert her.episodes_written == len(episodes) > N
    assert len(data) == sum(len(e) for e in episodes) * 5  # 1 real + k = 4 relabelled each
    lengths = {len(e) for e in episodes}
    assert len(lengths) > 1, "all episodes had the same length: terminations were not exercised"

    relabelled = data[data["goal_step"] >= 0]
    real = data[data["goal_step"] < 0]
    assert len(relabelled) == 4 * len(real)
    for td in relabelled:
        ep = episodes[int(td["episode"])]
        t, t_goal = int(td["step"]), int(td["goal_step"])
        length = len(ep)
        # the transition is the real one at step t of that episode
        torch.testing.assert_close(td["observation"], ep[t]["observation"])
        torch.testing.assert_close(td["action"], ep[t]["action"])
        torch.testing.assert_close(td["next", "achieved_goal"], ep[t]["next", "achieved_goal"])
        # the goal is the episode's achieved goal after step t_goal, at an allowed step
        torch.testing.assert_close(td["desired_goal"], ep[t_goal]["next", "achieved_goal"])
        torch.testing.assert_close(td["next", "desired_goal"], td["desired_goal"])
        if strategy == "future":
            assert t <= t_goal < length
        elif strategy == "final":
            assert t_goal == length - 1
        else:
            assert 0 <= t_goal < length
        # reward and termination: the MDP's goal test for the new goal
        reached = (
            torch.linalg.vector_norm(td["next", "achieved_goal"] - td["desired_goal"]) <= env.goal_tolerance
        )
        assert bool(td["next", "terminated"]) == bool(reached)
        assert td["next", "reward"].item() == (0.0 if reached else -1.0)
        # truncated: the real step hit the time limit and the new goal is not reached there
        truncated = bool(ep[t]["next", "truncated"]) and not bool(reached)
        assert bool(td["next", "truncated"]) == truncated
        assert bool(td["next", "done"]) == (bool(reached) or truncated)
    # a future goal taken at the step itself is reached by construction
    same = relabelled[relabelled["goal_step"] == relabelled["step"]]
    assert len(same) and same["next", "terminated"].all()
    # the time limit was exercised: relabelled copies of truncated real steps were checked
    assert (real["next", "truncated"].any()) and len(relabelled[relabelled["step"] == T - 1])


def test_real_transitions_keep_the_env_reward_and_flags():
    env, her, episodes = _collect("future")
    real = her.buffer[:][her.buffer[:]["goal_step"] < 0]
    for td in real[:200]:
        src = episodes[int(td["episode"])][int(td["step"])]
        for key in [("next", "reward"), ("next", "terminated"), ("next", "truncated"), "desired_goal"]:
            torch.testing.assert_close(td[key], src[key])
    # exactly the last transition of each episode is done
    for e, ep in enumerate(episodes[:20]):
        rows = real[real["episode"] == e]
        assert rows["next", "done"].reshape(-1).tolist() == [False] * (len(ep) - 1) + [True]


def test_no_relabelling_strategies():
    _, her, episodes = _collect("none")
    assert len(her) == sum(len(e) for e in episodes)
    _, her0, episodes0 = _collect("future", k=0)
    assert len(her0) == sum(len(e) for e in episodes0)


def test_bad_her_config():
    with pytest.raises(
        ValueError,
        match=r"her.strategy 'futur' is unknown; expected one of \['future', 'final', 'episode', 'none'\]",
    ):
        HERConfig("futur")
    with pytest.raises(ValueError, match=r"her.k must be an integer >= 0, got -1"):
        HERConfig("future", -1)
    her = HindsightReplay(4, 10, 0.1, 100, 8)
    with pytest.raises(ValueError, match=r"expected a batch of shape \(4, F\)"):
        her.extend(make_env("dual_arm", num_envs=2).rollout(3))
