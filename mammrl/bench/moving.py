"""Planning among moving obstacles: the learned planner against the space-time search and the
naive static plan, open loop and closed loop, on the same held-out queries with random phases.

Rows (every plan re-checked in space-time, certified, and densely at ``--instants`` instants
per move):

- ``learned``: the trained run's :class:`~mammrl.planners.moving.TimedPolicyPlanner` with the
  run's evaluation options (the mean's rollout, then noisy retries), all queries in one batch
  and, for the per-query times, ``--single`` queries one at a time;
- ``ompl rrt_connect (space-time)``: :class:`~mammrl.planners.spacetime.SpaceTimePlanner`, one
  query at a time, OMPL's simplification;
- ``naive static plan``: RRT-Connect among the obstacles at t = 0, timed at the joints' limits,
  executed (:class:`~mammrl.planners.spacetime.StaticTimedPlanner`).

Then the closed loop: each query's phases shifted by a random amount the plans did not know.
The learned policy executes by re-reading the world every step
(:func:`~mammrl.evaluation.moving.closed_loop`: its mean action, or, on the first
``--replan-queries``, the planner's first step from a fresh plan in the sensed world); the
open-loop plans are played as planned
(:func:`~mammrl.evaluation.moving.execute_plans`) and meet the obstacles where they really are.

Targets (issue 28): learned success >= 97% with every trajectory certified free; mean execution
time over the queries both solve <= the space-time planner's; median planning time <= 1/10 of
its; closed loop >= 95% reached without contact.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import torch

from mammrl.agents.checkpoint import restore_actor
from mammrl.bench.common import check_counts, print_table
from mammrl.envs import EnvConfig
from mammrl.evaluation.moving import closed_loop, execute_plans
from mammrl.planners.moving import TimedPolicyPlanner
from mammrl.planners.result import TimedPlanResult
from mammrl.planners.spacetime import SpaceTimePlanner, StaticTimedPlanner
from mammrl.problem import make_query_set
from mammrl.problem.sampling import Stream, stream_generator
from mammrl.scene import load_scene
from mammrl.scene.spacetime import scene_step_duration

__all__ = ["dense_contact", "run"]

SEARCH = "ompl rrt_connect (space-time)"


def dense_contact(
    scene, path: np.ndarray, times: np.ndarray, phase: np.ndarray, layout, instants: int
) -> bool:
    """A timed plan meets an obstacle at one of ``instants`` evenly spaced instants of a move:
    its rest-to-rest configuration then against the obstacles then (independent of the
    certified pieces)."""
    u = np.linspace(0.0, 1.0, instants)
    share = np.where(u <= 0.5, 2 * u**2, 1 - 2 * (1 - u) ** 2)
    q = (path[:-1, None] + share[None, :, None] * (path[1:] - path[:-1])[:, None]).reshape(-1, scene.dof)
    t = (times[:-1, None] + u[None] * np.diff(times)[:, None]).reshape(-1)
    rows = scene.obstacles_at(
        t, np.tile(phase, (len(t), 1)), None if layout is None else np.tile(layout, (len(t), 1, 1))
    )
    return not bool(scene.is_valid(torch.as_tensor(q), obstacles=torch.as_tensor(rows)).all())


def _figures(scene, result: TimedPlanResult, phase, obstacles, instants: int) -> dict[str, float]:
    ok = result.success
    lay = None if obstacles is None else np.asarray(obstacles)
    certified = ~execute_plans(scene, result, phase, lay)
    dense = [
        dense_contact(
            scene, result.paths[i], result.times[i], phase[i], None if lay is None else lay[i], instants
        )
        for i in np.flatnonzero(ok)
    ]
    return {
        "success": float(ok.mean()),
        "certified": bool(certified[ok].all()),
        "dense_misses": int(np.sum(dense)),
        "collided": float(np.mean(result.collided)) if result.collided is not None else 0.0,
    }


def _per_query_ms(planner, qs, idx) -> np.ndarray:
    out = []
    for i in idx:
        own = None if qs.obstacles is None else qs.obstacles[i : i + 1]
        t0 = time.perf_counter()
        planner.plan(qs.start[i : i + 1], qs.goal[i : i + 1], own, phase=qs.phase[i : i + 1].numpy())
        out.append((time.perf_counter() - t0) * 1e3)
    return np.array(out)


def run(
    run_dir: str | None,
    queries: int = 1000,
    single: int = 200,
    baseline_single: int | None = None,
    seed: int = 0,
    time_limit: float = 2.0,
    instants: int = 20,
    scene_name: str | None = None,
    attempts: int | None = None,
    action_noise: float | None = None,
    replan_queries: int = 200,
) -> dict[str, dict[str, float]]:
    """Print both tables and the verdicts; return each row's figures. Without ``run_dir``, the
    baselines alone on ``scene_name`` (the horizon then from the default MDP)."""
    check_counts(
        options=False, queries=queries, single=single, instants=instants, replan_queries=replan_queries
    )
    learned = None
    if run_dir is not None:
        actor, scene, env_cfg, options = restore_actor(run_dir)
        if scene_name is not None and scene_name != scene.name:
            raise ValueError(f"--scene {scene_name!r}: run {run_dir!r} was trained on scene {scene.name!r}")
        if not scene.has_motion:
            raise ValueError(
                f"run {run_dir!r} was trained on scene {scene.name!r}, which has no moving obstacle"
            )
        if attempts is not None:
            options["attempts"] = attempts
        if action_noise is not None:
            options["action_noise"] = action_noise
        learned = TimedPolicyPlanner(actor, scene, env_cfg, seed=seed, **options)  # as from_run
    elif scene_name is None:
        raise ValueError("give a run (--run) or, for the baselines alone, a scene (--scene)")
    else:
        scene, env_cfg = load_scene(scene_name), EnvConfig.from_file()
        if not scene.has_motion:
            raise ValueError(f"--scene {scene_name!r} has no moving obstacle")
    step_time = scene_step_duration(scene, env_cfg.alpha, env_cfg.noise_std)  # the timed MDP's
    qs = make_query_set(scene, queries, seed, env_cfg.goal_tolerance)
    phase = qs.phase.numpy()
    search = SpaceTimePlanner(scene, time_limit=time_limit, horizon=env_cfg.max_steps * step_time, seed=seed)
    naive = StaticTimedPlanner(scene, seed=seed)
    n_single = min(single, queries)
    n_base = min(baseline_single or queries, queries)
    sub = slice(0, n_base)

    results: dict[str, TimedPlanResult] = {}
    ms: dict[str, np.ndarray] = {}
    batched = math.nan
    if learned is not None:
        t0 = time.perf_counter()
        results["learned"] = learned.plan(qs.start, qs.goal, qs.obstacles, phase=phase)
        batched = (time.perf_counter() - t0) * 1e3 / queries
        ms["learned"] = _per_query_ms(learned, qs, range(n_single))
    results[SEARCH] = search.plan(qs.start[sub], qs.goal[sub], _rows(qs, sub), phase=phase[sub])
    ms[SEARCH] = results[SEARCH].query_time_s * 1e3
    t0 = time.perf_counter()
    results["naive static plan"] = naive.plan(qs.start[sub], qs.goal[sub], _rows(qs, sub), phase=phase[sub])
    ms["naive static plan"] = np.full(n_base, (time.perf_counter() - t0) * 1e3 / n_base)
    both = results[SEARCH].success & (results["learned"].success[:n_base] if learned is not None else True)
    figures: dict[str, dict[str, float]] = {}
    rows = []
    for name, res in results.items():
        m = len(res.success)
        f = _figures(scene, res, phase[:m], _rows(qs, slice(0, m)), instants)
        mine = both & res.success[:n_base]  # the naive plan's own successes among them
        f["execution_s"] = float(res.duration[:n_base][mine].mean()) if mine.any() else math.nan
        f["median_ms"], f["p95_ms"] = float(np.median(ms[name])), float(np.quantile(ms[name], 0.95))
        figures[name] = f
        rows.append([
            name, f"{m}", f"{f['success']:.3f}", "yes" if f["certified"] else "NO", f"{f['dense_misses']}",
            f"{f['collided']:.3f}", f"{f['execution_s']:.2f}", f"{f['median_ms']:.1f}", f"{f['p95_ms']:.1f}",
        ])  # fmt: skip
    title = (
        f"{scene.name}: {queries:,} held-out queries with random phases (search: {time_limit:g} s per query; "
    )
    if learned is not None:
        figures["learned"]["batched_ms"] = batched
        title += f"learned per-query times over {n_single}, batched {batched:.1f} ms per query; "
    solvers = "both solve" if learned else "the search solves"
    title += f"execution time over the {int(both.sum())} queries {solvers})"
    print_table(
        title,
        torch.device("cpu"),
        ["planner", "queries", "success", "certified", f"dense misses ({instants}/move)", "hit or met",
         "mean execution (s)", "median ms", "p95 ms"],
        rows,
    )  # fmt: skip

    gen = stream_generator(seed, Stream.SHIFT)
    shift = torch.rand(phase.shape, generator=gen, dtype=torch.float64).numpy() * 2 * math.pi
    shifted = phase + shift * (scene.layouts.phase_high > scene.layouts.phase_low)  # a drawn phase only
    loop_rows = []
    if learned is not None:
        m = min(replan_queries, queries)
        for key, label, count, replan in (
            ("closed_loop", "act every step", queries, False),
            ("closed_loop_replan", "replanning every step", m, True),
        ):
            loop = closed_loop(
                learned,
                qs.start[:count],
                qs.goal[:count],
                shifted[:count],
                _rows(qs, slice(0, count)),
                replan,
            )
            figures[key] = {"reached": float(loop.reached.mean()), "contact": float(loop.contact.mean())}
            loop_rows.append([
                f"learned, closed loop ({label})", f"{count}", f"{loop.reached.mean():.3f}",
                f"{loop.contact.mean():.3f}",
            ])  # fmt: skip
    for name, res in results.items():
        m, played = len(res.success), res.success
        met = execute_plans(scene, res, shifted[:m], _rows(qs, slice(0, m)))
        figures[f"{name}, open loop"] = {
            "reached": float((played & ~met).mean()),
            "contact": float(met[played].mean()),
        }
        loop_rows.append([
            f"{name}, played as planned", f"{m}", f"{(played & ~met).mean():.3f}", f"{met[played].mean():.3f}"
        ])  # fmt: skip
    print_table(
        f"{scene.name}: the obstacles' phases shifted by a random amount unknown to the plan",
        torch.device("cpu"),
        ["execution", "queries", "reached without contact", "contact (of the plans played)"],
        loop_rows,
    )
    if learned is not None:
        l, s = figures["learned"], figures[SEARCH]
        verdicts = {
            "success >= 0.97, certified": l["success"] >= 0.97 and l["certified"] and l["dense_misses"] == 0,
            "mean execution <= space-time's": l["execution_s"] <= s["execution_s"],
            "median planning <= 1/10 of space-time's": l["median_ms"] <= s["median_ms"] / 10,
            "closed loop >= 0.95": max(
                figures["closed_loop"]["reached"], figures["closed_loop_replan"]["reached"]
            )
            >= 0.95,
        }
        print(
            "verdicts: " + "; ".join(f"{k}: {'met' if v else 'MISSED'}" for k, v in verdicts.items()) + "\n"
        )
    return figures


def _rows(qs, sub: slice):
    return None if qs.obstacles is None else qs.obstacles[sub]


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench moving", description=__doc__)
    p.add_argument("--run", help="a trained run (its directory or checkpoint) on a moving scene")
    p.add_argument("--scene", help="the run's scene; without --run, the baselines alone on this scene")
    p.add_argument("--queries", type=int, default=1000)
    p.add_argument("--single", type=int, default=200, help="queries the learned planner plans one at a time")
    p.add_argument("--baseline-queries", type=int, help="queries the baselines plan (default: all)")
    p.add_argument("--time-limit", type=float, default=2.0, help="the space-time search's seconds per query")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--attempts", type=int, help="the learned planner's racing rollouts (default: the run's)")
    p.add_argument(
        "--action-noise", type=float, help="the noise of all racers but the mean (default: the run's)"
    )
    p.add_argument("--replan-queries", type=int, default=200, help="queries executed replanning every step")
    a = p.parse_args(argv)
    run(
        a.run, a.queries, a.single, a.baseline_queries, a.seed, a.time_limit,
        scene_name=a.scene, attempts=a.attempts, action_noise=a.action_noise, replan_queries=a.replan_queries,
    )  # fmt: skip
