"""HER on TorchRL's HERReplayBuffer: episodes are stored whole, and every relabelled goal
is an achieved goal of its own episode at a step the strategy allows, with the reward and
termination of the MDP's goal test."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs.utils import RandomPolicy

from mammrl.agents import HERConfig, HindsightReplay
from mammrl.agents.checkpoint import CheckpointError
from mammrl.envs import make_env

N, T, BATCH = 8, 12, 256


def _collect(strategy: str, k: int = 4, scene: str = "dual_arm", frames_per_env: int = 40, **env_kw):
    """Random-policy batches from a batched env whose episodes end at different times;
    the test keeps its own copy of every trajectory to check the buffer against."""
    torch.manual_seed(0)  # the random policy draws from the global generator
    env = make_env(scene, num_envs=N, seed=3, max_steps=T, eta=5.0, **env_kw)  # a wide goal radius
    her = HindsightReplay(
        N,
        T,
        env.goal_tolerance,
        100_000,
        BATCH,
        HERConfig(strategy, k),
        generator=torch.Generator().manual_seed(0),
    )
    collector = Collector(
        env, RandomPolicy(env.action_spec), frames_per_batch=N * 5, total_frames=N * frames_per_env
    )
    truth, episodes = {}, []  # env row -> its current episode's steps; finished episodes in order
    for batch in collector:
        for f in range(batch.shape[1]):
            step = batch[:, f]
            for i in range(N):
                truth.setdefault(i, []).append(step[i])
            for i in torch.nonzero(step["next", "done"].reshape(-1)).flatten().tolist():
                episodes.append(torch.stack(truth.pop(i)))  # written in increasing env order
        her.extend(batch)
    collector.shutdown()
    return env, her, episodes


def _reached(td, tol):
    """The MDP's goal test, computed here: ||q_next - goal|| <= eta * alpha."""
    return torch.linalg.vector_norm(td["next", "achieved_goal"] - td["desired_goal"], dim=-1) <= tol


def _check_relabelled(batch, stored, tol, strategy, episode_of, ratio=0.8):
    """TorchRL relabels the first int(n * ratio) rows of a batch: check each of them (also one
    whose new goal happens to equal its own) against its episode (``episode_of(row)``: its
    stored steps in order). Returns the mask of the rows whose goal changed."""
    relabelled = (batch["desired_goal"] != stored["desired_goal"]).any(-1)
    first = torch.arange(len(batch)) < int(len(batch) * ratio)
    assert not relabelled[~first].any()  # the others are the stored rows
    for i in torch.nonzero(first).flatten().tolist():
        td, t = batch[i], int(stored[i]["step"])
        ep = episode_of(stored[i])
        # the transition is the stored one at step t of that episode, with another goal
        for key in ("observation", "action", ("next", "observation"), ("next", "achieved_goal")):
            torch.testing.assert_close(td[key], stored[i][key])
        torch.testing.assert_close(td["next", "desired_goal"], td["desired_goal"])
        # the goal is a next achieved goal of the same episode, at a step the strategy allows
        same = (ep["next", "achieved_goal"] == td["desired_goal"]).all(-1)
        steps = ep["step"][same]
        assert len(steps), "the relabelled goal is no achieved goal of its own episode"
        if strategy == "future":
            assert (steps >= t).any()
        elif strategy == "final":
            torch.testing.assert_close(td["desired_goal"], ep["next", "achieved_goal"][-1])
        # reward and termination: the MDP's goal test for the new goal
        reached = bool(_reached(td, tol))
        assert bool(td["next", "terminated"]) == reached
        assert td["next", "reward"].item() == (0.0 if reached else -1.0)
        truncated = bool(stored[i]["next", "truncated"]) and not reached
        assert bool(td["next", "truncated"]) == truncated
        assert bool(td["next", "done"]) == (reached or truncated)
    return relabelled


def test_episodes_are_stored_whole_and_in_order():
    env, her, episodes = _collect("future")
    data = her.buffer[:]
    lengths = [len(e) for e in episodes]
    assert her.episodes_written == len(episodes) > N and len(set(lengths)) > 1  # terminations exercised
    assert len(her) == her.transitions_written == sum(lengths)  # real transitions only
    real = torch.cat(list(episodes))
    for key in ["observation", "desired_goal", "action", ("next", "achieved_goal"), ("next", "reward")]:
        torch.testing.assert_close(data[key], real[key])
    for key in [("next", "terminated"), ("next", "truncated"), ("next", "done")]:
        assert torch.equal(data[key], real[key])
    assert data["episode"].tolist() == [e for e, n in enumerate(lengths) for _ in range(n)]
    assert data["step"].tolist() == [t for n in lengths for t in range(n)]
    # exactly the last transition of each episode is done: where HERReplayBuffer ends it
    assert (
        torch.nonzero(data["next", "done"].reshape(-1)).flatten().tolist()
        == (torch.tensor(lengths).cumsum(0) - 1).tolist()
    )


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
def test_relabelled_goals_come_from_their_own_episode_and_follow_the_goal_test(strategy):
    env, her, episodes = _collect(strategy)
    stored_all = her.buffer[:]
    by_episode = lambda s: stored_all[stored_all["episode"] == int(s["episode"])]  # noqa: E731
    n_relabelled, reached = 0, 0
    for _ in range(4):
        batch, info = her.buffer.sample(BATCH, return_info=True)
        stored = her.buffer[info["index"]]
        relabelled = _check_relabelled(batch, stored, env.goal_tolerance, strategy, by_episode)
        # TorchRL relabels the first int(n * her_ratio) rows; the others are the stored rows
        assert relabelled[int(BATCH * 0.8) :].sum() == 0
        for key in [("next", "reward"), ("next", "terminated"), ("next", "done"), "desired_goal"]:
            assert torch.equal(batch[key][~relabelled], stored[key][~relabelled])
        n_relabelled += int(relabelled.sum())
        reached += int(batch["next", "terminated"][relabelled].sum())
    # a goal drawn at the step itself (or the final step, for final) is reached: exercised
    assert reached > 0
    assert n_relabelled >= 4 * int(BATCH * 0.8) - 8  # almost all: a goal may equal the stored one


@pytest.mark.parametrize("k", [1, 4])
def test_relabelled_fraction_is_k_over_k_plus_1(k):
    her = _synthetic_replay(HERConfig("episode", k), capacity=1000)
    assert her.buffer.her_ratio == k / (k + 1)
    batch, info = her.buffer.sample(BATCH, return_info=True)
    stored = her.buffer[info["index"]]
    fraction = float((batch["desired_goal"] != stored["desired_goal"]).any(-1).float().mean())
    assert abs(fraction - k / (k + 1)) <= 1 / BATCH


@pytest.mark.parametrize("config", [HERConfig("none", 4), HERConfig("future", 0)])
def test_no_relabelling(config):
    her = _synthetic_replay(config, capacity=1000)
    assert her.buffer.her_ratio == 0.0
    batch, info = her.buffer.sample(BATCH, return_info=True)
    assert (batch == her.buffer[info["index"]]).all()


def _synthetic_episodes(lengths, dof=2, seed=0, first_id=0):
    """Episodes (E, max(lengths)) in the collector's layout, with random achieved goals and
    ``obstacles`` per episode; ``first_id`` is written into ``desired_goal`` to tell them apart."""
    g = torch.Generator().manual_seed(seed)
    e, t = len(lengths), max(lengths)
    q = torch.rand(e, t + 1, dof, generator=g)
    goal = torch.full((e, t, dof), 10.0) + torch.arange(first_id, first_id + e).reshape(e, 1, 1)
    done = torch.zeros(e, t, 1, dtype=torch.bool)
    done[torch.arange(e), torch.tensor(lengths) - 1] = True
    obstacles = torch.rand(e, 1, 3, 9, generator=g).expand(e, t, 3, 9)
    next_ = {"observation": q[:, 1:], "achieved_goal": q[:, 1:], "desired_goal": goal}
    next_ |= {"reward": -torch.ones(e, t, 1), "terminated": torch.zeros_like(done), "truncated": done}
    ep = {"observation": q[:, :-1], "achieved_goal": q[:, :-1], "desired_goal": goal, "obstacles": obstacles}
    ep |= {"action": torch.zeros(e, t, dof), "next": next_ | {"done": done}}
    return TensorDict(ep, batch_size=[e, t]), torch.tensor(lengths)


def _synthetic_replay(config, capacity, lengths=(5, 9, 3, 7) * 5, batch=BATCH):
    her = HindsightReplay(1, 12, 0.05, capacity, batch, config, generator=torch.Generator().manual_seed(1))
    ep, length = _synthetic_episodes(list(lengths))
    for i in range(len(length)):  # one at a time: an extend longer than the storage overwrites itself
        her.add_episodes(ep[i : i + 1], length[i : i + 1])
    return her


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
def test_an_episode_across_the_wrap_of_a_full_storage_keeps_its_goals(strategy):
    """Capacity 40, episodes of 7: the sixth episode runs from row 35 on round to row 1, and
    the oldest one left (only its last 5 steps) is an episode of its own."""
    her = _synthetic_replay(HERConfig(strategy, 4), capacity=40, lengths=(7,) * 6)
    data = her.buffer[:]
    assert data["episode"][:2].tolist() == [5, 5] and data["episode"][35:].tolist() == [5] * 5
    assert data["episode"][2:7].tolist() == [0] * 5  # the oldest episode, without its first 2 steps

    def episode_of(s):  # its rows in step order, round the wrap
        rows = data[data["episode"] == int(s["episode"])]
        return rows[rows["step"].argsort()]

    seen = set()
    for _ in range(8):
        batch, info = her.buffer.sample(return_info=True)
        stored = her.buffer[info["index"]]
        relabelled = _check_relabelled(batch, stored, 0.05, strategy, episode_of)
        seen |= set(stored["episode"][relabelled].tolist())
    assert {0, 5} <= seen


def test_layouts_are_kept():
    """On a scene that draws a layout per episode, a relabelled transition keeps its own row's
    layout, and every step of an episode has that episode's layout."""
    env, her, episodes = _collect("episode", scene="dual_arm_layouts", frames_per_env=15)
    data = her.buffer[:]
    assert "obstacles" in data.keys() and torch.equal(data["obstacles"], data["next", "obstacles"])
    for e in range(len(episodes)):
        rows = data["obstacles"][data["episode"] == e]
        assert (rows == rows[0]).all()
    assert len({tuple(data["obstacles"][data["episode"] == e][0].flatten().tolist()) for e in range(3)}) == 3
    batch, info = her.buffer.sample(return_info=True)
    stored = her.buffer[info["index"]]
    assert (batch["desired_goal"] != stored["desired_goal"]).any()
    assert torch.equal(batch["obstacles"], stored["obstacles"])
    assert torch.equal(batch["next", "obstacles"], stored["obstacles"])


def test_state_dict_round_trip_continues_the_same_samples(tmp_path):
    from mammrl.training.loop import load_replay

    her = _synthetic_replay(HERConfig("future", 4), capacity=40, lengths=(7,) * 6, batch=32)
    her.sample()
    torch.save(her.state_dict(), tmp_path / "replay.pt")
    gen_state = her.generator.get_state()
    after = [her.sample() for _ in range(3)]

    again = HindsightReplay(1, 12, 0.05, 40, 32, HERConfig("future", 4), generator=torch.Generator())
    load_replay(again, tmp_path / "replay.pt")
    again.generator.set_state(gen_state)  # the loop restores the HER stream from last.pt
    assert (again.buffer[:] == her.buffer[:]).all()
    assert (again.episodes_written, again.transitions_written) == (6, 42)
    for a in after:
        assert (again.sample() == a).all()
    # writing goes on at the same cursor
    more = _synthetic_episodes([3], first_id=9)
    her.add_episodes(*more)
    again.add_episodes(*more)
    assert (again.buffer[:] == her.buffer[:]).all()


def test_a_replay_of_the_old_format_is_refused_clearly(tmp_path):
    from mammrl.training.loop import load_replay

    old = {"buffer": {"_storage": {}}, "episodes_written": 3, "transitions_written": 150}
    torch.save(old, tmp_path / "replay.pt")
    her = HindsightReplay(1, 12, 0.05, 40, 32)
    with pytest.raises(CheckpointError, match=r"replay\.pt holds a replay in the format before .*delete it"):
        load_replay(her, tmp_path / "replay.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(CheckpointError, match=r"junk\.pt could not be read as a saved replay"):
        load_replay(her, tmp_path / "junk.pt")
    with pytest.raises(ValueError, match=r"replay state format None, expected 2"):
        her.load_state_dict(old)


def test_bad_her_config_and_bad_episodes():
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
    ep, length = _synthetic_episodes([4, 6])
    with pytest.raises(
        ValueError, match=r"the last step of every episode written to the replay must be done"
    ):
        her.add_episodes(ep, torch.tensor([4, 5]))
    with pytest.raises(ValueError, match=r"episode lengths must be in \[1, 6\], got \[0, 6\]"):
        her.add_episodes(ep, torch.tensor([0, 6]))
    assert len(her) == 0


def test_moving_obstacles_keep_their_next_poses_and_a_hit_stays_a_hit():
    """Among moving obstacles a transition stores the obstacles' next poses (where they are one
    step later), and a relabelled step that ended with the arm hit keeps its reward and its end
    whatever its new goal."""
    env, her, _ = _collect("future", scene="dual_arm_moving", frames_per_env=40)
    data = her.buffer[:]
    step = env.step_time
    assert not torch.equal(data["obstacles"], data["next", "obstacles"])
    assert data["next", "collided"].any(), "random moves among the bar must get hit sometimes"
    # over one step the bar moves its velocity times the step, up to its acceleration's share
    moved = data["next", "obstacles"][:, 0, 0] - data["obstacles"][:, 0, 0]
    curve = 0.5 * (2 * torch.pi / 4.0) ** 2 * 0.1 * step**2  # a_max T^2 / 2 of the 4 s, 0.1 m sine
    assert ((moved - data["obstacle_velocity"][:, 0, 0] * step).abs() <= curve + 1e-5).all()
    for _ in range(5):
        batch, info = her.buffer.sample(return_info=True)
        stored = her.buffer[info["index"]]
        rows = stored["next", "collided"].reshape(-1)
        if rows.any():
            break
    assert rows.any()
    torch.testing.assert_close(batch["next", "reward"][rows], stored["next", "reward"][rows])
    assert batch["next", "terminated"][rows].all() and batch["next", "done"][rows].all()
    assert (stored["next", "reward"][rows] <= -1).all() and (stored["next", "reward"][rows] < -1).any()
