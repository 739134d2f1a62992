"""Planning latency: milliseconds per query of every planner on the same held-out queries.

One trained run plans the queries (the evaluation stream of the seed, as ``python -m
mammrl.evaluate``) with the paper's procedure and with the evaluation's (8 attempts, final
approach, exact moves), each by the plain-tensor rollout (``rollout="fast"``, the default)
and by the TorchRL environment's (``rollout="env"``, the baseline), beside PRM, the
near-optimal reference and the OMPL planners where ``ompl`` is installed. Every path is
validated by the same certified check (``mammrl.evaluation.core``). Per row: success, the mean
cost over the queries every row solved, and milliseconds per query, one query at a time
(median and p95 over ``--single`` queries) and batched (all queries in one call, where the
planner batches). The collision checker's cost per configuration at batch 1 (compiled, torch
and MuJoCo) and a path's validation (certified and points only) close the table.

Targets (issue 11): the fast learned planner, evaluation's procedure, one query at a time,
median <= 3 ms and p95 <= 10 ms; >= 2,000 queries/s batched over 1,000; the same answers as
the environment's rollout (success within 0.2 points, mean cost within 0.5%); the checker
<= 20 us per configuration at batch 1.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from mammrl.agents.checkpoint import restore_actor
from mammrl.bench.common import median_time, print_table
from mammrl.evaluation.core import evaluate_planners, plan_one_at_a_time
from mammrl.planners import PAPER_PROCEDURE, PolicyPlanner, validate_paths
from mammrl.planners.ompl import OMPL_PLANNERS
from mammrl.planners.prm import DEFAULT_CACHE_DIR
from mammrl.planners.registry import baseline_rows, get
from mammrl.problem import make_query_set
from mammrl.problem.procedure import configured


def run(
    run_dir: str,
    queries: int = 1000,
    single: int = 1000,
    baseline_single: int = 100,
    seed: int = 0,
    n_samples: int = 35_000,
    cache_dir: str | None = DEFAULT_CACHE_DIR,
    ompl: bool = True,
    ompl_time_limit: float | None = None,
) -> dict[str, dict[str, float]]:
    """Print the tables and the verdicts; return per planner its success, cost and times."""
    actor, scene, env_cfg, options = restore_actor(run_dir)
    qs = make_query_set(scene, queries, seed, env_cfg.goal_tolerance)
    noise = {"action_noise": options.get("action_noise")}
    batching: dict = {}
    evaluation = configured().as_options(("attempts", "final_approach", "exact_moves")) | noise
    for name, procedure in (("paper", PAPER_PROCEDURE), ("evaluation", evaluation)):
        for rollout in ("fast", "env"):
            batching[f"learned, {name}, {rollout}"] = PolicyPlanner(
                actor, scene, env_cfg, rollout=rollout, **procedure
            )
    kinds = dict.fromkeys(batching, get("learned").kind)
    sections = {
        "prm": {"n_samples": n_samples},
        "reference": {"n_samples": n_samples},
        "ompl": {"planners": list(OMPL_PLANNERS) if ompl else [], "time_limit": ompl_time_limit},
    }
    planners = {}  # one query at a time is how OMPL plans: those times are its own
    for row, entry, section in baseline_rows(sections, sep=" "):
        (batching if entry.batched else planners)[row] = entry.factory(section, cache_dir)(scene)
        kinds[row] = entry.kind
    ev = evaluate_planners(batching, scene, qs, batched=True)
    single_times = {}
    if planners:
        one = evaluate_planners(planners, scene, qs, batched=False)
        ev.records.update(one.records)
        single_times = {name: one.records[name].time_s * 1e3 for name in planners}
    summary = ev.summarize()
    start, goal = qs.start.double().numpy(), qs.goal.double().numpy()
    figures, rows = {}, []
    for name, row in summary.items():
        if name in single_times:
            times, batch_ms = single_times[name], None
        else:
            slow = name.endswith(", env") or kinds[name] == "reference"
            n = min(baseline_single if slow else single, queries)
            times = np.array(plan_one_at_a_time(batching[name], start[:n], goal[:n])[2]) * 1e3
            batch_ms = float(np.mean(ev.records[name].time_s) * 1e3)
        figures[name] = {
            "success": row["success"],
            "cost": row["path_cost"],
            "median_ms": float(np.median(times)),
            "p95_ms": float(np.percentile(times, 95)),
            "batched_ms": batch_ms,
        }
        rows.append(
            [
                name,
                f"{row['success']:.3f}",
                f"{row['path_cost']:.4f}",
                f"{np.median(times):.2f}",
                f"{np.percentile(times, 95):.2f}",
                f"{len(times)}",
                "-" if batch_ms is None else f"{batch_ms:.3f} ({1e3 / batch_ms:,.0f}/s)",
            ]
        )
    common = next(iter(summary.values()))["common_queries"]
    print_table(
        f"planning latency on {scene.name}, run {run_dir}: {queries} queries; "
        f"cost over the {common} all rows solved",
        torch.device("cpu"),
        [
            "planner",
            "success",
            "mean cost (rad)",
            "ms, median",
            "ms, p95",
            "queries one at a time",
            "ms/query batched",
        ],
        rows,
    )
    reference = next(name for name, kind in kinds.items() if kind == "reference")
    _checker_rows(scene, ev.records[reference].paths, figures)
    _verdicts(figures)
    return figures


def _checker_rows(scene, paths, figures: dict) -> None:
    """The checker at batch 1 and a path's validation, certified and by points."""
    from mammrl.scene.reference import MujocoChecker
    from mammrl.scene.scene import Scene

    torch_scene = Scene(scene.spec, compiled=False)
    q = scene.sample_uniform(64, torch.Generator().manual_seed(0))
    q64 = q.double().numpy()
    mujoco = MujocoChecker(scene.spec)
    cpu = torch.device("cpu")
    per = {
        "compiled (numba)": median_time(lambda: [scene.compiled.is_valid(x) for x in q64], 7, cpu) / len(q64),
        "torch, batch 1": median_time(lambda: [torch_scene.is_valid(x) for x in q[:8]], 7, cpu) / 8,
        "MuJoCo, batch 1": median_time(lambda: [mujoco.in_collision(x[None]) for x in q64], 7, cpu)
        / len(q64),
    }
    figures["checker_us"] = {k: v * 1e6 for k, v in per.items()}
    rows = [[name, f"{t * 1e6:.1f}"] for name, t in per.items()]
    good = [p for p in paths if p is not None][:100]
    for certified in (True, False) if good else ():
        label = "certified" if certified else "points only"
        t = median_time(lambda c=certified: _validate(scene, good, c), 3, cpu) / len(good)
        figures[f"validate_ms_{'certified' if certified else 'points'}"] = t * 1e3
        rows.append([f"validate a reference path at 0.01 rad, {label}", f"{t * 1e6:.1f}"])
    print_table(
        "collision checks: microseconds per configuration (batch 1) or per path", cpu, ["check", "us"], rows
    )


def _validate(scene, paths, certified: bool):
    if certified:
        return validate_paths(scene, paths, 0.01)
    return [bool(scene.segment_valid(p[:-1], p[1:], 0.01, certified=False).all()) for p in paths]


def _verdicts(f: dict) -> None:
    fast, env = f["learned, evaluation, fast"], f["learned, evaluation, env"]
    checks = [
        ("one query, median <= 3 ms", fast["median_ms"] <= 3.0, f"{fast['median_ms']:.2f} ms"),
        ("one query, p95 <= 10 ms", fast["p95_ms"] <= 10.0, f"{fast['p95_ms']:.2f} ms"),
        (
            "batched >= 2,000 queries/s",
            1e3 / fast["batched_ms"] >= 2000,
            f"{1e3 / fast['batched_ms']:,.0f}/s",
        ),
        (
            "success within 0.2 points of the env rollout",
            abs(fast["success"] - env["success"]) <= 0.002,
            f"{fast['success']:.3f} vs {env['success']:.3f}",
        ),
        (
            "mean cost within 0.5% of the env rollout",
            abs(fast["cost"] / env["cost"] - 1) <= 0.005,
            f"{100 * (fast['cost'] / env['cost'] - 1):+.2f}%",
        ),
        (
            "checker <= 20 us at batch 1",
            f["checker_us"]["compiled (numba)"] <= 20,
            f"{f['checker_us']['compiled (numba)']:.1f} us",
        ),
    ]
    print("targets (learned planner, evaluation's procedure, fast rollout):")
    for text, ok, value in checks:
        print(f"- {text}: {value} ({'meets' if ok else 'MISSES'})")
    speed = env["median_ms"] / fast["median_ms"]
    print(f"- one query, fast rollout against the env rollout: {speed:.1f}x faster (median)")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench latency", description=__doc__.split("\n\n")[0])
    p.add_argument("--run", required=True, help="a training run directory (or checkpoint)")
    p.add_argument("--queries", type=int, default=1000)
    p.add_argument("--single", type=int, default=1000, help="queries timed one at a time")
    p.add_argument(
        "--baseline-single", type=int, default=100, help="... for the env rollout and the reference"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--samples", type=int, default=35_000, help="PRM and reference roadmap samples")
    p.add_argument("--no-ompl", action="store_true", help="leave out the OMPL planners")
    p.add_argument(
        "--ompl-time-limit", type=float, default=None, help="seconds per query (default: each planner's)"
    )
    a = p.parse_args(argv)
    run(
        a.run, a.queries, a.single, a.baseline_single, a.seed, a.samples,
        ompl=not a.no_ompl, ompl_time_limit=a.ompl_time_limit,
    )  # fmt: skip
