"""Demonstrations (PRM paths; among moving obstacles the timed MDP's own episodes) become
episodes that follow the MDP's own rules."""

import numpy as np
import pytest
import torch

from mammrl.agents import HERConfig, HindsightReplay
from mammrl.envs import EnvConfig, make_query_set
from mammrl.planners import PRMPlanner
from mammrl.scene import load_scene
from mammrl.training.demos import add_demonstrations, demonstration_episodes, path_moves


def test_path_moves_are_alpha_apart_along_the_path():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.5]])  # arc length 1.5
    pts = path_moves(path, 0.4)
    # arc length 0, 0.4, 0.8, the vertex at 1.0 (no move cuts the corner), 1.2, then the end
    expected = [[0, 0], [0.4, 0], [0.8, 0], [1.0, 0.0], [1.0, 0.2], [1.0, 0.5]]
    np.testing.assert_allclose(pts, expected, atol=1e-12)


@pytest.fixture(scope="module")
def demos():
    scene = load_scene("dual_arm")
    env_cfg = EnvConfig.from_file()
    qs = make_query_set(scene, 6, seed=4, min_distance=env_cfg.goal_tolerance)
    result = PRMPlanner(scene, cache_dir=None, n_samples=600, k=10).plan(qs.start, qs.goal)
    ok = [i for i, p in enumerate(result.paths) if p is not None]
    assert ok, "the small roadmap solved nothing"
    ep, length = demonstration_episodes(scene, env_cfg, [result.paths[i] for i in ok], qs.goal[ok])
    return scene, env_cfg, qs.start[ok], qs.goal[ok], ep, length


def test_demonstrations_follow_the_mdp(demos):
    scene, cfg, start, goal, ep, length = demos
    for r, n in enumerate(length.tolist()):
        q, a, q_next = ep["observation"][r, :n], ep["action"][r, :n], ep["next", "observation"][r, :n]
        torch.testing.assert_close(q[0], start[r])
        assert (torch.linalg.vector_norm(a, dim=-1) <= 1 + 1e-5).all()  # legal actions
        torch.testing.assert_close(q_next, q + cfg.alpha * a, atol=1e-5, rtol=0)  # the noise-free move
        torch.testing.assert_close(q[1:], q_next[:-1])
        assert scene.segment_valid(q, q_next, 0.01).all()  # no move the MDP would refuse
        dist = torch.linalg.vector_norm(q_next - goal[r], dim=-1)
        assert dist[-1] <= cfg.goal_tolerance and (dist[:-1] > cfg.goal_tolerance).all()
        reward, terminated = ep["next", "reward"][r, :n, 0], ep["next", "terminated"][r, :n, 0]
        assert reward.tolist() == [-1.0] * (n - 1) + [0.0]
        assert terminated.tolist() == [False] * (n - 1) + [True]
        assert torch.equal(ep["next", "done"][r, :n, 0], terminated)
        assert not ep["next", "truncated"][r, :n].any()
        torch.testing.assert_close(ep["achieved_goal"][r, :n], q)
        torch.testing.assert_close(ep["next", "achieved_goal"][r, :n], q_next)
        for key in ("desired_goal", ("next", "desired_goal")):
            torch.testing.assert_close(ep[key][r, :n], goal[r].expand(n, -1))


def test_demonstrations_go_through_her(tmp_path):
    scene, cfg = load_scene("dual_arm"), EnvConfig.from_file()
    replay = HindsightReplay(4, cfg.max_steps, cfg.goal_tolerance, 10_000, 64, HERConfig("future", 2))
    prm = {"n_samples": 600, "k": 10}
    n = add_demonstrations(replay, scene, cfg, 5, seed=0, prm=prm, cache_dir=str(tmp_path))
    assert 0 < n <= 5 and replay.episodes_written == n
    # stored as whole episodes of real transitions, each ending done at the goal
    data = replay.buffer[: len(replay)]
    assert len(replay) == replay.transitions_written
    assert data["episode"].unique().tolist() == list(range(n))
    assert (data["step"][1:] == torch.where(data["next", "done"][:-1, 0], 0, data["step"][:-1] + 1)).all()
    assert int(data["next", "done"].sum()) == int(data["next", "terminated"].sum()) == n
    # and relabelled when sampled, with the goal test's reward
    batch = replay.sample()
    dist = torch.linalg.vector_norm(batch["next", "achieved_goal"] - batch["desired_goal"], dim=-1)
    assert torch.equal(batch["next", "terminated"][:, 0], dist <= cfg.goal_tolerance)
    relabelled = (batch["desired_goal"] != replay.buffer[batch["index"]]["desired_goal"]).any(-1)
    assert 0 < relabelled.sum() == relabelled[: int(64 * 2 / 3)].sum()  # among the first 2/3 only
    assert add_demonstrations(replay, scene, cfg, 0, seed=0, prm=prm, cache_dir=None) == 0


def test_shortcut_demonstrations_are_shorter_and_still_legal(tmp_path):
    """With shortcut every demonstrated episode is at most as long as the one
    from PRM's own path, some are shorter, and every move still passes the segment check."""
    scene, cfg = load_scene("dual_arm"), EnvConfig.from_file()
    prm = {"n_samples": 600, "k": 10}
    lengths = {}
    for shortcut in (False, True):
        replay = HindsightReplay(4, cfg.max_steps, cfg.goal_tolerance, 10_000, 8, HERConfig("none", 0))
        add_demonstrations(replay, scene, cfg, 12, 3, prm, str(tmp_path), shortcut=shortcut)
        data = replay.buffer[: len(replay)]
        assert scene.segment_valid(data["observation"], data["next", "observation"], 0.01).all()
        lengths[shortcut] = len(replay)
    assert lengths[True] < lengths[False]


def test_a_run_with_demonstrations_starts_from_them(tmp_path, caplog):
    from mammrl.training.loop import train
    from tests.training.test_train import config

    cfg = config("demos.episodes=4", "demos.n_samples=600", "train.max_frames=64", "eval.num_queries=2")
    with caplog.at_level("INFO", logger="mammrl.train"):
        train(cfg, tmp_path / "run")
    assert "PRM demonstrations into the replay" in caplog.text


def test_moving_scene_demonstrations_are_the_timed_mdps_own_arrivals():
    """Among moving obstacles the demonstrations are episodes of the timed MDP: each one a chain
    of the environment's steps (the straight action, legal), ending done at its first arrival,
    free of hits; they go into the replay like any other episode."""
    from mammrl.training.demos import scripted_episodes

    scene, cfg = load_scene("dual_arm_moving"), EnvConfig.from_file()
    ep, length = scripted_episodes(scene, cfg, 20, seed=0)
    assert len(length) == 20
    for r, n in enumerate(length.tolist()):
        q, a, q_next = ep["observation"][r, :n], ep["action"][r, :n], ep["next", "observation"][r, :n]
        assert (torch.linalg.vector_norm(a, dim=-1) <= 1 + 1e-5).all()
        torch.testing.assert_close(q[1:], q_next[:-1])
        torch.testing.assert_close(ep["time"][r, 1:n], ep["next", "time"][r, : n - 1])
        done = ep["next", "done"][r, :, 0]
        assert done[:n].tolist() == [False] * (n - 1) + [True] and not done[n:].any()
        assert bool(ep["next", "success"][r, n - 1]) and not ep["next", "collided"][r, :n].any()
        dist = torch.linalg.vector_norm(q_next[-1] - ep["desired_goal"][r, 0])
        assert dist <= cfg.goal_tolerance
    replay = HindsightReplay(4, cfg.max_steps, cfg.goal_tolerance, 10_000, 64, HERConfig("future", 2))
    assert add_demonstrations(replay, scene, cfg, 20, seed=0, prm={}, cache_dir=None) == 20
    assert replay.transitions_written == int(length.sum())


def test_a_familys_demonstrations_are_rrt_connect_paths_each_in_its_own_cell():
    """On a family's template every demonstration is a query in its own drawn cell, and its
    episode carries that cell: every move is legal and collision-free in it, an empty arm
    slot's joints never move, and the episode ends at the goal as the MDP's would."""
    from mammrl.scene.cells import load_cell_scene
    from mammrl.training.demos import layout_episodes

    scene, cfg = load_cell_scene("workcells"), EnvConfig.from_file()
    ep, length = layout_episodes(scene, cfg, 4, seed=3)
    assert len(length) >= 3
    cells = ep["obstacles"][:, 0]
    assert len({tuple(c.flatten().tolist()) for c in cells}) == len(length)  # one cell each
    assert (ep["obstacles"] == cells[:, None]).all()  # the same cell at every step
    assert not scene.cells.check(cells.numpy())[1].any()  # members of the family
    for r, n in enumerate(length.tolist()):
        q, a, q_next = ep["observation"][r, :n], ep["action"][r, :n], ep["next", "observation"][r, :n]
        own = cells[r].expand(n, *cells.shape[1:]).to(scene.dtype)
        assert (torch.linalg.vector_norm(a, dim=-1) <= 1 + 1e-5).all()
        torch.testing.assert_close(q_next, q + cfg.alpha * a, atol=1e-5, rtol=0)
        assert scene.segment_valid(q, q_next, 0.01, obstacles=own).all()
        still = ~scene.joint_mask(own[:1])[0]
        assert still.any() == (scene.cells.arms_present(own[:1]).sum() < scene.cells.num_arms)
        assert (a[:, still] == 0).all()
        goal = ep["desired_goal"][r, 0]
        assert torch.linalg.vector_norm(q_next[-1] - goal) <= cfg.goal_tolerance
        assert ep["next", "terminated"][r, :n, 0].tolist() == [False] * (n - 1) + [True]
