"""The learned planner's procedure, ablated on one trained run (docs/planning.md).

Every variant plans the same held-out queries (the evaluation stream of the seed, as
``python -m mammrl.evaluate``), batched, beside PRM and the near-optimal reference; costs,
% of PRM, gap and roughness are over the queries every row solved. The variants add one
option at a time to the paper's procedure (one deterministic rollout):

- ``paper``: attempts=1;
- ``+ samples``: attempts=4, every action of the three extra rollouts sampled;
- ``+ final approach``: the last step lands on the goal;
- ``+ exact moves``: moves checked at the validation spacing during the rollout;
- ``sample when stuck``: the extra rollouts follow the mean and sample only while stuck
  (the fast preset's planner);
- ``... 8 attempts``: the same with 8 rollouts (``python -m mammrl.evaluate``'s default).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from mammrl.agents.checkpoint import restore_actor
from mammrl.bench.common import print_table
from mammrl.envs import EnvConfig
from mammrl.evaluation.core import evaluate_planners
from mammrl.planners import PAPER_PROCEDURE, PolicyPlanner
from mammrl.planners.prm import DEFAULT_CACHE_DIR
from mammrl.planners.registry import get
from mammrl.problem import make_query_set

#: Each variant is the one above it with these options changed.
STEPS: list[tuple[str, dict]] = [
    ("paper", {}),
    ("+ samples", {"attempts": 4, "sampling": "always"}),
    ("+ final approach", {"final_approach": True}),
    ("+ exact moves", {"exact_moves": True}),
    ("sample when stuck", {"sampling": "stuck"}),
    ("... 8 attempts", {"attempts": 8}),
]


def _cumulative(steps: list[tuple[str, dict]]) -> dict[str, dict]:
    out, options = {}, dict(PAPER_PROCEDURE)
    for name, change in steps:
        options = out[name] = {**options, **change}
    return out


VARIANTS: dict[str, dict] = _cumulative(STEPS)


def run(
    run_dir: str,
    queries: int = 100,
    seed: int = 0,
    n_samples: int = 35_000,
    cache_dir: str | None = DEFAULT_CACHE_DIR,
) -> dict[str, dict[str, float]]:
    actor, scene, env_cfg, _ = restore_actor(run_dir)  # one actor for every variant
    qs = make_query_set(scene, queries, seed, EnvConfig.from_file().goal_tolerance)
    planners: dict = {name: PolicyPlanner(actor, scene, env_cfg, **opts) for name, opts in VARIANTS.items()}
    for name in ("prm", "reference"):  # the rows every variant is measured against
        planners[name] = get(name).factory({"n_samples": n_samples}, cache_dir)(scene)
    ev = evaluate_planners(planners, scene, qs, batched=True)
    summary = ev.summarize()
    common = next(iter(summary.values()))["common_queries"]
    prm, ref = ev.records["prm"], ev.records["reference"]
    rows = []
    for name, row in summary.items():
        r = ev.records[name]
        own = r.success & prm.success & ref.success  # this row's solved queries
        pct_own = 100 * r.cost[own].mean() / prm.cost[own].mean() if own.any() else float("nan")
        gap_own = 100 * np.mean(r.cost[own] / ref.cost[own] - 1) if own.any() else float("nan")
        rough_own = np.mean(r.roughness[own]) if own.any() else float("nan")
        rows.append(
            [
                name,
                f"{row['success']:.3f}",
                f"{row.get('cost_percent_of_prm', float('nan')):.1f}",
                f"{row.get('gap_to_reference_percent', float('nan')):+.1f}%",
                f"{row['roughness']:.0f}",
                f"{pct_own:.1f}",
                f"{gap_own:+.1f}%",
                f"{rough_own:.0f}",
                f"{row['time_ms_median']:.2f}",
            ]
        )
    head = ["procedure", "success", "% of PRM", "gap to ref.", "roughness"]
    head += ["% of PRM, own", "gap, own", "roughness, own", "ms/query"]
    title = (
        f"learned planner of {run_dir} on {queries} queries: % of PRM, gap to the reference and roughness "
        f"over the {common} queries all rows solved, then ('own') over the queries each row solved"
    )
    print_table(title, torch.device("cpu"), head, rows)
    return summary


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench planner", description=__doc__)
    p.add_argument("--run", required=True, help="a training run directory (or checkpoint)")
    p.add_argument("--queries", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--samples", type=int, default=35_000, help="PRM and reference roadmap samples")
    a = p.parse_args(argv)
    run(a.run, a.queries, a.seed, a.samples)
