"""How the learned planner and the baselines scale with the number of arms.

One row per scene, read from finished work (nothing is trained or planned again): an
evaluation directory of ``python -m mammrl.evaluate scene=S runs.sac=RUN queries.num=1000
queries.batched=true`` and the training run it evaluated. Per scene: dof, arms, the fraction
of the evaluation's straight-line queries that are blocked, the run's wall time to 95% and
99% held-out success and the final success with the paper's procedure (the run's own
held-out evaluation, ``eval.num_queries`` queries of the evaluation stream: with the
defaults the same 1,000 as the evaluation's), the final success with the evaluation's
procedure (its Table 3), the mean cost relative to the near-optimal reference over the
queries both solved,
planning time per query, and PRM's roadmap (samples, k, build time from its cache) and
queries (time, success) beside the reference's time. The last line checks the targets.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np
import torch
import yaml

from mammrl.bench.common import print_table
from mammrl.scene import load_scene, parse_scene_spec
from mammrl.training.logger import read_metric

__all__ = ["row", "run"]

#: Held-out success each scene must reach in its default budget, and the cost bound.
TARGETS = {"dual_arm": 0.99, "dual_arm_4dof": 0.99, "triple_arm": 0.99, "quad_arm": 0.98, "hex_arm": 0.90}
COST_TARGET = 1.05


def _time_to(run: Path, level: float) -> float:
    for r in read_metric(run, "eval/success_rate"):
        if r["value"] >= level:
            return r["time_s"]
    return math.nan


def _last(run: Path, *metrics: str) -> float:
    """The last value of the first of ``metrics`` that the run logged."""
    for metric in metrics:
        rows = read_metric(run, metric)
        if rows:
            return rows[-1]["value"]
    return math.nan


def _records(eval_dir: Path, name: str) -> list[dict]:
    return json.loads((eval_dir / f"planner_{name}.json").read_text())["queries"]


def row(eval_dir: Path, learned: str = "sac") -> dict[str, float | str]:
    """The figures of one scene from its evaluation directory (and the run it names)."""
    eval_dir = Path(eval_dir)
    cfg = yaml.safe_load((eval_dir / "config.yaml").read_text())
    name = learned.split("+")[0]  # "sac+shortcut": the sac run's paths, shortcut
    if not (cfg.get("runs") or {}).get(name):
        raise ValueError(f"{eval_dir} evaluated no run named {name!r} (runs.{name}=RUN)")
    run = Path(cfg["runs"][name])
    if not (run / "metrics.csv").is_file():
        raise FileNotFoundError(f"{eval_dir} evaluated {run}, which is not a run directory with metrics.csv")
    scene = load_scene(parse_scene_spec(cfg["scene"], source=str(eval_dir / "config.yaml")))
    with open(eval_dir / "table3.csv") as f:
        table = {r["planner"]: r for r in csv.DictReader(f)}
    ours = _records(eval_dir, learned)
    ratio = math.nan  # an evaluation without the reference (reference.enabled=false) has none
    if "reference" in table:
        ref = _records(eval_dir, "reference")
        both = [i for i, (a, b) in enumerate(zip(ours, ref, strict=True)) if a["success"] and b["success"]]
        ratio = float(np.mean([ours[i]["cost"] / ref[i]["cost"] for i in both])) if both else math.nan
    start = torch.tensor([q["start"] for q in ours], dtype=scene.dtype)
    goal = torch.tensor([q["goal"] for q in ours], dtype=scene.dtype)
    blocked = float((~scene.segment_valid(start, goal, float(cfg["validate_step"]))).float().mean())
    prm = {}
    if "prm" in table:
        from mammrl.planners import make_prm

        planner = make_prm(scene, {k: v for k, v in cfg["prm"].items() if k != "enabled"}, cfg["cache_dir"])
        cached = planner._load()  # the roadmap the evaluation built; never built again here
        build_s = cached.build_s if cached is not None else math.nan
        prm = {"samples": planner.params.n_samples, "k": planner.params.k, "build_s": build_s}
    return {
        "scene": scene.name,
        "dof": scene.dof,
        "arms": len(scene.arm_names),
        "blocked": blocked,
        "t95": _time_to(run, 0.95),
        "t99": _time_to(run, 0.99),
        "success": float(table[learned]["success"]),
        # the run's own procedure when that is the paper's (it then logs no separate figure)
        "success_paper": _last(run, "eval/success_rate_deterministic", "eval/success_rate"),
        "cost_ratio": ratio,
        "has_reference": "reference" in table,
        "plan_ms": float(table[learned]["time_ms_median"]),
        "prm_samples": prm.get("samples", math.nan),
        "prm_k": prm.get("k", math.nan),
        "prm_build_s": prm.get("build_s", math.nan),
        "prm_ms": float(table["prm"]["time_ms_median"]) if "prm" in table else math.nan,
        "prm_success": float(table["prm"]["success"]) if "prm" in table else math.nan,
        "ref_ms": float(table["reference"]["time_ms_median"]) if "reference" in table else math.nan,
        "queries": len(ours),
    }


def _f(x: float | str, spec: str) -> str:
    if isinstance(x, str):
        return x
    return "-" if math.isnan(x) else format(x, spec)


def _seconds(x: float) -> str:
    return "not reached" if math.isnan(x) else f"{x:.0f} s"


def _verdict(r: dict, target: float) -> str:
    """The targets line of one scene; without a cost against the reference (none in the
    evaluation, or no query both solved) the cost target is reported as not checked."""
    success = f"{r['scene']}: success {r['success']:.3f} (target >= {target})"
    if math.isnan(r["cost_ratio"]):
        why = (
            "no query solved by both it and the reference"
            if r.get("has_reference", True)
            else "no reference in the evaluation (reference.enabled=false)"
        )
        verdict = "meets the success target" if r["success"] >= target else "MISSES the success target"
        return (
            f"{success}, cost against the reference: - ({why}) on {r['queries']} queries: "
            f"{verdict}; the cost target (<= {COST_TARGET}) is not checked"
        )
    ok = r["success"] >= target and r["cost_ratio"] <= COST_TARGET
    return (
        f"{success}, cost {r['cost_ratio']:.3f}x the reference (target <= {COST_TARGET}) on "
        f"{r['queries']} queries: {'meets' if ok else 'MISSES'} the targets"
    )


def run(eval_dirs: list[Path], learned: str = "sac") -> list[dict]:
    rows = [row(d, learned) for d in eval_dirs]
    header = [
        "scene", "dof", "arms", "lines blocked", "time to 95%", "time to 99%", "success",
        "success (paper's)", "cost / reference", "plan ms/query", "PRM samples, k",
        "PRM build s", "PRM ms/query", "PRM success", "reference ms/query",
    ]  # fmt: skip
    cells = [
        [
            r["scene"],
            str(r["dof"]),
            str(r["arms"]),
            _f(r["blocked"], ".3f"),
            _seconds(r["t95"]),
            _seconds(r["t99"]),
            _f(r["success"], ".3f"),
            _f(r["success_paper"], ".3f"),
            _f(r["cost_ratio"], ".3f"),
            _f(r["plan_ms"], ".1f"),
            f"{_f(r['prm_samples'], ',.0f')}, {_f(r['prm_k'], '.0f')}",
            _f(r["prm_build_s"], ".1f"),
            _f(r["prm_ms"], ".1f"),
            _f(r["prm_success"], ".3f"),
            _f(r["ref_ms"], ".1f"),
        ]
        for r in rows
    ]
    print_table(f"Scaling with the number of arms ({learned})", torch.device("cpu"), header, cells)
    for r in rows:
        target = TARGETS.get(r["scene"])
        if target is None:
            continue
        print(_verdict(r, target))
    return rows


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench scaling", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "evals", nargs="+", type=Path, help="evaluation directories of mammrl.evaluate, one per scene"
    )
    p.add_argument("--learned", default="sac", help="the learned planner's row: sac, or sac+shortcut")
    a = p.parse_args(argv)
    for d in a.evals:
        if not (d / "table3.csv").is_file():
            raise FileNotFoundError(f"{d} is not an evaluation directory (no table3.csv)")
    run(a.evals, a.learned)
