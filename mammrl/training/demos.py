"""Demonstrations from a classical planner, written into the replay before training starts.

PRM plans random training queries (their own random stream of the seed). With ``shortcut``
each path is first shortened greedily, as the reference planner does, so that the replay
holds near-shortest paths rather than PRM's detours (off by default: such paths graze the
obstacles, and on quad_arm they halved the early held-out success). Each path is cut into
the MDP's moves: points along it at arc-length spacing alpha, plus every vertex of the path
(so a move never cuts a corner: each lies on one segment that was validated, and no
demonstrated move is one the MDP would refuse), the action of a move being its displacement
over alpha (norm <= 1, a legal action), the reward and termination the MDP's own goal test.
The episode ends at the first point within eta * alpha of the goal, as an episode of the
environment would. Demonstrated moves carry no environment noise. The episodes enter the
replay as the collector's do (:meth:`mammrl.agents.HindsightReplay.add_episodes`), and HER
relabels them like any other episode (Ha et al. 2020 mix BiRRT paths in likewise).

On a scene that draws its obstacles per episode (layouts, a family's cells) a roadmap would
serve one workcell only: each demonstration is its own drawn layout's query, planned by OMPL's
RRT-Connect with simplification in that layout, and its episode carries the layout as the
collector's do.

Among moving obstacles a PRM path is not timed: the demonstrations are episodes of the timed
MDP itself (:func:`scripted_episodes`), from the environment's own random resets, by a
scripted policy that heads straight at the goal; the episodes that arrive are kept.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from mammrl.agents import HindsightReplay
from mammrl.envs import EnvConfig, MAMEnv, goal_reached, goal_reward
from mammrl.planners import PRMPlanner, make_ompl
from mammrl.planners.reference import shortcut as shortcut_path
from mammrl.problem.sampling import Stream, sample_queries, stream_generator
from mammrl.scene import Scene

__all__ = [
    "add_demonstrations",
    "demonstration_episodes",
    "layout_episodes",
    "path_moves",
    "scripted_episodes",
]


def path_moves(path: np.ndarray, alpha: float) -> np.ndarray:
    """Points along ``path`` (L, dof) at arc length alpha apart and at its vertices, from its
    start to exactly its end: consecutive points are at most alpha apart, on one segment."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.union1d(np.arange(0.0, arc[-1], alpha), arc)
    i = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(seg) - 1)
    frac = np.where(seg[i] > 0, (s - arc[i]) / np.where(seg[i] > 0, seg[i], 1.0), 0.0)
    return path[i] + frac[:, None] * (path[i + 1] - path[i])


def demonstration_episodes(
    scene: Scene,
    env_cfg: EnvConfig,
    paths: list[np.ndarray],
    goals: torch.Tensor,
    obstacles: torch.Tensor | None = None,
) -> tuple[TensorDict, torch.Tensor]:
    """The MDP episodes (E, max_steps) that follow ``paths``, in the collector's layout of env
    steps (``observation``, ..., ``("next", "reward")``, ``("next", "done")``, ...), and their
    lengths (E,); paths that need more than ``max_steps`` moves are left out. ``obstacles``
    (one layout per path) goes into every step of its episode."""
    t_max, dof, dtype = env_cfg.max_steps, scene.dof, scene.dtype
    rows, lengths, kept = [], [], []
    for i, (path, goal) in enumerate(zip(paths, goals, strict=True)):
        pts = torch.as_tensor(path_moves(np.asarray(path, dtype=np.float64), env_cfg.alpha), dtype=dtype)
        reached = goal_reached(pts[1:], goal.expand(len(pts) - 1, dof), env_cfg.goal_tolerance)
        if not bool(reached.any()):
            continue
        n = int(torch.nonzero(reached)[0]) + 1  # moves up to the first point within the goal ball
        if n > t_max:
            continue
        rows.append((pts[: n + 1], goal))
        lengths.append(n)
        kept.append(i)
    e = len(rows)

    def zeros(*shape, dtype=dtype):
        return torch.zeros(e, t_max, *shape, dtype=dtype)

    q_keys = ("observation", "achieved_goal", "desired_goal")
    ep = TensorDict(
        {k: zeros(dof) for k in (*q_keys, "action")}
        | {
            "next": {k: zeros(dof) for k in q_keys}
            | {"reward": zeros(1)}
            | {k: zeros(1, dtype=torch.bool) for k in ("terminated", "truncated", "done")}
        },
        batch_size=[e, t_max],
    )
    if obstacles is not None:
        lay = torch.as_tensor(obstacles)[kept].to(dtype)
        ep["obstacles"] = lay[:, None].expand(e, t_max, *lay.shape[1:]).clone()
    for r, ((pts, goal), n) in enumerate(zip(rows, lengths, strict=True)):
        q, q_next = pts[:n], pts[1 : n + 1]
        done = goal_reached(q_next, goal.expand(n, dof), env_cfg.goal_tolerance).unsqueeze(-1)
        ep["observation"][r, :n] = ep["achieved_goal"][r, :n] = q
        ep["next", "observation"][r, :n] = ep["next", "achieved_goal"][r, :n] = q_next
        ep["desired_goal"][r, :n] = ep["next", "desired_goal"][r, :n] = goal
        action = (q_next - q) / env_cfg.alpha
        ep["action"][r, :n] = action / torch.linalg.vector_norm(action, dim=-1, keepdim=True).clamp(min=1.0)
        ep["next", "reward"][r, :n] = goal_reward(done, dtype)
        ep["next", "terminated"][r, :n] = ep["next", "done"][r, :n] = done
    return ep, torch.tensor(lengths, dtype=torch.long)


def add_demonstrations(
    replay: HindsightReplay,
    scene: Scene,
    env_cfg: EnvConfig,
    episodes: int,
    seed: int,
    prm: dict,
    cache_dir: str | None,
    shortcut: bool = False,
) -> int:
    """Plan ``episodes`` random queries with PRM (``prm``: its parameters) and write the paths
    it finds (shortcut first, with ``shortcut``) into ``replay``; returns how many episodes
    were written. A scene that draws its obstacles gets RRT-Connect's paths, each in its own
    layout (:func:`layout_episodes`); a moving one the timed MDP's (:func:`scripted_episodes`)."""
    if episodes <= 0:
        return 0
    if scene.layouts is not None:  # a roadmap serves one workcell
        episodes_of = scripted_episodes if scene.has_motion else layout_episodes
        ep, length = episodes_of(scene, env_cfg, episodes, seed)
        replay.add_episodes(ep, length)
        return len(length)
    start, goal = sample_queries(
        scene, episodes, stream_generator(seed, Stream.DEMO, scene.device), env_cfg.goal_tolerance
    )
    planner = PRMPlanner(scene, cache_dir=cache_dir, **prm)
    result = planner.plan(start, goal)
    ok = [i for i, p in enumerate(result.paths) if p is not None]
    paths = [result.paths[i] for i in ok]
    if shortcut:
        paths = [shortcut_path(scene, p, planner.params.edge_step) for p in paths]
    ep, length = demonstration_episodes(scene, env_cfg, paths, goal[ok].cpu())
    replay.add_episodes(ep, length)  # the path of the collector's finished episodes
    return len(length)


def layout_episodes(
    scene: Scene, env_cfg: EnvConfig, episodes: int, seed: int, seconds: float = 1.0
) -> tuple[TensorDict, torch.Tensor]:
    """The episodes of ``episodes`` random queries, each in its own layout drawn like the
    environment's (the seed's DEMO_LAYOUT stream; queries from its DEMO stream), along the
    paths RRT-Connect with simplification finds in ``seconds``; the queries it does not solve
    are left out."""
    layouts = scene.sample_layouts(episodes, generator=stream_generator(seed, Stream.DEMO_LAYOUT))
    obstacles = torch.as_tensor(layouts, dtype=scene.dtype, device=scene.device)
    start, goal = sample_queries(
        scene, episodes, stream_generator(seed, Stream.DEMO, scene.device), env_cfg.goal_tolerance, obstacles
    )
    rrt = make_ompl(scene, {"planner": "rrt_connect", "time_limit": seconds, "seed": seed}, "demos")
    result = rrt.plan(start, goal, obstacles)
    ok = [i for i, p in enumerate(result.paths) if p is not None]
    return demonstration_episodes(
        scene, env_cfg, [result.paths[i] for i in ok], goal[ok].cpu(), obstacles[ok].cpu()
    )


def scripted_episodes(
    scene: Scene, env_cfg: EnvConfig, episodes: int, seed: int, batch: int = 256, max_batches: int = 100
) -> tuple[TensorDict, torch.Tensor]:
    """``episodes`` arriving episodes (E, max_steps) of the timed MDP, in the collector's layout,
    and their lengths (E,): each step the action straight at the goal (its displacement over
    alpha, on the unit ball), from the environment's resets (its own stream of the seed's
    DEMO stream); fewer if ``max_batches`` batches of ``batch`` episodes do not hold as many."""
    env_seed = int(torch.randint(2**31 - 1, (1,), generator=stream_generator(seed, Stream.DEMO)))
    env = MAMEnv(scene, batch, env_cfg, env_seed)
    kept: list[TensorDict] = []
    lengths: list[torch.Tensor] = []
    for _ in range(max_batches):
        if sum(len(x) for x in lengths) >= episodes:
            break
        td, steps = env.reset(), []
        state = list(td.keys())  # what an observation holds: each step's and the next state's
        for _ in range(env_cfg.max_steps):
            d = (td["desired_goal"] - td["observation"]) / env_cfg.alpha
            td["action"] = d / torch.linalg.vector_norm(d, dim=-1, keepdim=True).clamp(min=1.0)
            td = env.step(td)
            steps.append(td.select(*state, "action", "next").clone())
            td = td["next"].select(*state)
        run = torch.stack(steps, 1)  # (batch, T)
        done = run["next", "done"].reshape(batch, -1)
        first = done.float().argmax(-1)  # each episode ends at its first done step
        rows = torch.arange(batch)
        arrived = done.any(-1) & run["next", "success"].reshape(batch, -1)[rows, first]
        kept.append(run[arrived])
        lengths.append(first[arrived] + 1)
    ep, length = torch.cat(kept)[:episodes], torch.cat(lengths)[:episodes]
    t = torch.arange(ep.shape[1]).expand(len(length), -1)
    ep["next", "done"][t >= length.unsqueeze(-1)] = False  # steps past an episode's end do not count
    return ep, length
