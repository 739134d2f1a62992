"""Planning latency: milliseconds per query of every planner on the same held-out queries.

One trained run plans the queries (the evaluation stream of the seed, as ``python -m
mammrl.evaluate``; on a scene with randomised obstacles, in held-out layouts) beside
OMPL's RRT-Connect and BIT* (each with OMPL's simplification; ``--ompl`` names others),
PRM and the near-optimal reference. The learned rows:

- ``learned``: the planner as a user runs it (``PolicyPlanner.from_run``): the evaluation's
  procedure (``conf/evaluate.yaml``: attempts, final approach, exact moves), its shortcut, and
  the RRT-Connect fallback for queries no rollout solves; compiled (``rollout="compiled"``);
- ``learned, raw``: the same rollouts without the shortcut and the fallback (the paper's
  claims are about raw rollouts); ``learned, paper``: one deterministic rollout;
- ``learned, fast`` and ``learned, env``: the ``learned`` procedure by the plain-tensor
  rollout and by the TorchRL environment's (the oracle the compiled kernel is tested against).

Every path is validated by the same certified check (``mammrl.evaluation.core``). Per row:
success, the mean cost over the queries every row solved, milliseconds per query one query
at a time (median and p95) and batched (all queries in one call, where the planner batches).
The collision checker's cost per configuration and a path's validation close the table.

Targets (issue 25), the ``learned`` row against RRT-Connect's: median <= 1/3 of its, p95 <=
its, success >= its, mean cost over the common queries <= its; on ``dual_arm`` also median
<= 1.5 ms, p95 <= 5 ms and >= 2,000 queries/s batched; the compiled rollout gives the env
rollout's answers (success within 0.2 points, mean cost within 0.5%).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from mammrl.agents.checkpoint import restore_actor
from mammrl.bench.common import median_time, print_table
from mammrl.evaluation.core import evaluate_planners, plan_one_at_a_time
from mammrl.planners import PAPER_PROCEDURE, PolicyPlanner, validate_paths
from mammrl.planners.prm import DEFAULT_CACHE_DIR
from mammrl.planners.registry import baseline_rows, get
from mammrl.problem import make_query_set
from mammrl.problem.procedure import CONFIG_KEYS, DEFAULT_FALLBACK, configured

#: OMPL's planners in the table by default (each with its simplification), RRT-Connect first:
#: the target. AORRTC is one ``--ompl`` away: in ompl 2.0.1 its solve() can run far past its
#: time limit on a query (minutes, on dual_arm), so it is not in the default rows.
OMPL_ROWS = ("rrt_connect", "bit_star")
TARGET = "ompl rrt_connect"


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
    scene_name: str | None = None,
    roadmaps: bool = True,
    ompl_planners: tuple[str, ...] = OMPL_ROWS,
) -> dict[str, dict[str, float]]:
    """Print the tables and the verdicts; return per planner its success, cost and times."""
    actor, scene, env_cfg, options = restore_actor(run_dir)
    if scene_name is not None and scene_name != scene.name:
        raise ValueError(f"--scene {scene_name!r}: run {run_dir!r} was trained on scene {scene.name!r}")
    qs = make_query_set(scene, queries, seed, env_cfg.goal_tolerance)
    noise = {"action_noise": options.get("action_noise")}
    # the evaluation's procedure (every config key of it), the policy alone; then as a user runs it
    evaluation = configured().as_options(CONFIG_KEYS) | noise | {"fallback": None}
    user = evaluation | {"shortcut": True, "fallback": DEFAULT_FALLBACK}
    procedures = {
        "learned": ("compiled", user),
        "learned, raw": ("compiled", evaluation),
        "learned, paper": ("compiled", PAPER_PROCEDURE),
        "learned, fast": ("fast", user),
        "learned, env": ("env", user),
    }
    batching = {
        name: PolicyPlanner(actor, scene, env_cfg, rollout=rollout, **procedure)
        for name, (rollout, procedure) in procedures.items()
    }
    kinds = dict.fromkeys(batching, get("learned").kind)
    layouts = qs.obstacles is not None
    sections = {
        "prm": {"n_samples": n_samples, "enabled": roadmaps and not layouts},
        "reference": {"n_samples": n_samples, "enabled": roadmaps and not layouts},
        "ompl": {"planners": list(ompl_planners) if ompl else [], "time_limit": ompl_time_limit},
    }
    planners = {}  # one query at a time is how OMPL plans: those times are its own
    for row, entry, section in baseline_rows(sections, sep=" "):
        (batching if entry.batched else planners)[row] = entry.factory(section, cache_dir)(scene)
        kinds[row] = entry.kind
    reference = next((name for name, kind in kinds.items() if kind == "reference"), None)
    baseline = "prm" if "prm" in kinds else None
    for name, planner in batching.items():  # numba's compile (or cache load) is not a query's time
        if kinds[name] == get("learned").kind:
            own = {} if qs.obstacles is None else {"obstacles": qs.obstacles[:1]}
            planner.plan(qs.start[:1], qs.goal[:1], **own)
    ev = evaluate_planners(batching, scene, qs, batched=True, reference=reference, baseline=baseline)
    single_times = {}
    if planners:
        one = evaluate_planners(planners, scene, qs, batched=False, reference=None, baseline=None)
        ev.records.update(one.records)
        single_times = {name: one.records[name].time_s * 1e3 for name in planners}
    summary = ev.summarize()
    start, goal = qs.start.double().numpy(), qs.goal.double().numpy()
    lay = None if qs.obstacles is None else qs.obstacles
    figures, rows = {}, []
    for name, row in summary.items():
        answered: list[str] = []
        if name in single_times:
            times, batch_ms = single_times[name], None
        else:
            slow = name.endswith(", env") or kinds[name] == "reference"
            n = min(baseline_single if slow else single, queries)
            own = None if lay is None else lay[:n]
            times = np.array(plan_one_at_a_time(batching[name], start[:n], goal[:n], answered, own)[2]) * 1e3
            batch_ms = float(np.mean(ev.records[name].time_s) * 1e3)
        fallback = sum(a not in ("", "learned") for a in answered)
        figures[name] = {
            "success": row["success"],
            "cost": row["path_cost"],
            "median_ms": float(np.median(times)),
            "p95_ms": float(np.percentile(times, 95)),
            "batched_ms": batch_ms,
            "fallback": fallback / max(len(answered), 1),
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
                f"{fallback}" if answered else "-",
            ]
        )
    common = next(iter(summary.values()))["common_queries"]
    print_table(
        f"planning latency on {scene.name}, run {run_dir}: {queries} queries"
        f"{' in held-out layouts' if layouts else ''}; cost over the {common} all rows solved",
        torch.device("cpu"),
        [
            "planner",
            "success",
            "mean cost (rad)",
            "ms, median",
            "ms, p95",
            "queries one at a time",
            "ms/query batched",
            "answered by the fallback",
        ],
        rows,
    )
    if reference is not None:
        _checker_rows(scene, ev.records[reference].paths, figures)
    _verdicts(figures, scene.name)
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


def _verdicts(f: dict, scene: str) -> None:
    """The issue's targets: the ``learned`` row against RRT-Connect's and the env rollout's."""
    me, env = f["learned"], f["learned, env"]
    checks = [
        (
            "compiled = env rollout: success within 0.2 points",
            abs(me["success"] - env["success"]) <= 0.002,
            f"{me['success']:.3f} vs {env['success']:.3f}",
        ),
        (
            "compiled = env rollout: mean cost within 0.5%",
            abs(me["cost"] / env["cost"] - 1) <= 0.005,
            f"{100 * (me['cost'] / env['cost'] - 1):+.2f}%",
        ),
    ]
    if scene == "dual_arm":
        checks += [
            ("one query, median <= 1.5 ms", me["median_ms"] <= 1.5, f"{me['median_ms']:.2f} ms"),
            ("one query, p95 <= 5 ms", me["p95_ms"] <= 5.0, f"{me['p95_ms']:.2f} ms"),
            (
                "batched >= 2,000 queries/s",
                1e3 / me["batched_ms"] >= 2000,
                f"{1e3 / me['batched_ms']:,.0f}/s",
            ),
        ]
    if TARGET in f:
        rc = f[TARGET]
        checks += [
            (
                "median <= 1/3 of RRT-Connect's",
                me["median_ms"] <= rc["median_ms"] / 3,
                f"{me['median_ms']:.2f} vs {rc['median_ms']:.2f} ms",
            ),
            (
                "p95 <= RRT-Connect's",
                me["p95_ms"] <= rc["p95_ms"],
                f"{me['p95_ms']:.2f} vs {rc['p95_ms']:.2f} ms",
            ),
            (
                "success >= RRT-Connect's",
                me["success"] >= rc["success"],
                f"{me['success']:.3f} vs {rc['success']:.3f}",
            ),
            (
                "mean cost <= RRT-Connect+simplification's",
                me["cost"] <= rc["cost"],
                f"{me['cost']:.4f} vs {rc['cost']:.4f} rad",
            ),
        ]
    print(f"targets (the learned row, compiled, shortcut and fallback on; {scene}):")
    for text, ok, value in checks:
        print(f"- {text}: {value} ({'meets' if ok else 'MISSES'})")
    print(f"- the fallback answered {100 * me['fallback']:.1f}% of the queries planned one at a time")
    for name in ("learned, fast", "learned, env"):
        speed = f[name]["median_ms"] / me["median_ms"]
        print(f"- one query, compiled against {name}: {speed:.1f}x faster (median)")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench latency", description=__doc__.split("\n\n")[0])
    p.add_argument("--run", required=True, help="a training run directory (or checkpoint)")
    p.add_argument("--scene", default=None, help="the run's scene (checked; default: the run's)")
    p.add_argument("--no-roadmaps", action="store_true", help="leave out PRM and the reference")
    p.add_argument(
        "--ompl", default=",".join(OMPL_ROWS), help="OMPL's planners, comma-separated (also aorrtc, prm_star)"
    )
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
        ompl=not a.no_ompl, ompl_time_limit=a.ompl_time_limit, scene_name=a.scene,
        roadmaps=not a.no_roadmaps, ompl_planners=tuple(x for x in a.ompl.split(",") if x),
    )  # fmt: skip
