"""``python -m mammrl.report SWEEP_DIR``: aggregate a sweep's jobs per group.

Jobs and groups come from :mod:`mammrl.evaluation.sweep`: every job directory below
SWEEP_DIR counts, grouped by the swept overrides other than the seed. Per group: the mean
over its finished seeds and a 95% bootstrap confidence interval (percentile, 10,000
resamples) of the final held-out success, path cost and cost relative to PRM, the latter
from the sweep's evaluation against PRM on one query set (``python -m mammrl.evaluate
sweep=SWEEP_DIR hydra.run.dir=SWEEP_DIR/evaluate``, whose ``table3.csv`` names each job
``<group>-seed<seed>``). Writes ``report.md``, ``report.csv`` and ``fig8_learning_curves.png``
(success against frames, mean and band over seeds) into SWEEP_DIR; failed jobs are listed
with their error, unfinished ones by path.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np

from mammrl.cli import command
from mammrl.evaluation.sweep import find_jobs
from mammrl.training.logger import read_metric

__all__ = ["aggregate", "bootstrap_ci", "main"]


def bootstrap_ci(values: list[float], n: int = 10_000, seed: int = 0) -> tuple[float, float, float]:
    """(mean, low, high): the mean and its 95% percentile-bootstrap interval."""
    x = np.asarray([v for v in values if not math.isnan(v)], dtype=float)
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    if len(x) == 1:
        return float(x[0]), float(x[0]), float(x[0])
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, len(x), (n, len(x)))].mean(axis=1)
    return float(x.mean()), float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def _series(job: Path, metric: str) -> list[tuple[int, float]]:
    if not (job / "metrics.csv").is_file():
        return []
    return [(int(r["frames"]), r["value"]) for r in read_metric(job, metric)]


def _prm_percents(sweep_dir: Path) -> dict[str, float]:
    """planner name -> cost % of PRM, from the sweep's evaluation (empty if none)."""
    table = Path(sweep_dir) / "evaluate" / "table3.csv"
    if not table.is_file():
        return {}
    with open(table) as f:
        return {
            r["planner"]: float(r["cost_percent_of_prm"])
            for r in csv.DictReader(f)
            if r.get("cost_percent_of_prm")
        }


def aggregate(sweep_dir: Path) -> dict[str, dict]:
    """group name -> its ``jobs`` (every job, :class:`~mammrl.evaluation.sweep.Job`), the
    final ``success``, ``cost`` and ``prm`` of each finished one, its ``curves`` and ``stats``
    (mean, low, high of each)."""
    groups: dict[str, dict] = {}
    prm = _prm_percents(sweep_dir)
    for job in find_jobs(sweep_dir):
        g = groups.setdefault(
            job.group, {"algo": job.algo, "jobs": [], "success": [], "cost": [], "prm": [], "curves": []}
        )
        g["jobs"].append(job)
        if job.status != "finished":
            continue
        success, cost = _series(job.path, "eval/success_rate"), _series(job.path, "eval/path_cost")
        g["success"].append(success[-1][1] if success else math.nan)
        g["cost"].append(cost[-1][1] if cost else math.nan)
        g["prm"].append(prm.get(job.name, math.nan))
        g["curves"].append(success)
    for g in groups.values():
        g["stats"] = {k: bootstrap_ci(g[k]) for k in ("success", "cost", "prm")}
    return groups


def _fmt(stat: tuple[float, float, float], spec: str) -> str:
    mean, lo, hi = stat
    return "-" if math.isnan(mean) else f"{mean:{spec}} [{lo:{spec}}, {hi:{spec}}]"


def write(sweep_dir: Path, groups: dict[str, dict]) -> dict[str, Path]:
    sweep_dir = Path(sweep_dir)
    lines = [
        f"Sweep {sweep_dir}: mean [95% bootstrap CI] over the finished seeds of each group",
        "",
        "| group | seeds finished | success | path cost (rad) | cost % of PRM |",
        "|---|---|---|---|---|",
    ]
    header = ["group", "algo", "jobs", "finished", "failed"]
    header += [f"{k}_{s}" for k in ("success", "cost", "prm_percent") for s in ("mean", "lo", "hi")]
    rows = [header]
    for name, g in groups.items():
        s, jobs = g["stats"], g["jobs"]
        done = sum(j.status == "finished" for j in jobs)
        failed = sum(j.status == "failed" for j in jobs)
        lines.append(
            f"| {name} | {done}/{len(jobs)} | {_fmt(s['success'], '.3f')} | {_fmt(s['cost'], '.3f')} "
            f"| {_fmt(s['prm'], '.1f')} |"
        )
        stats = [f"{v:.6g}" for k in ("success", "cost", "prm") for v in s[k]]
        rows.append([name, g["algo"], str(len(jobs)), str(done), str(failed), *stats])
    jobs = [j for g in groups.values() for j in g["jobs"]]
    failed = [f"- {j.path}: {j.error}" for j in jobs if j.status == "failed"]
    if failed:
        lines += ["", "Failed jobs:", "", *failed]
    unfinished = [f"- {j.path}" for j in jobs if j.status == "unfinished"]
    if unfinished:
        lines += ["", "Unfinished jobs (no done.json nor failed.json: running, or killed):", "", *unfinished]
    files = {"markdown": sweep_dir / "report.md", "csv": sweep_dir / "report.csv"}
    files["markdown"].write_text("\n".join(lines) + "\n")
    with open(files["csv"], "w", newline="") as f:
        csv.writer(f).writerows(rows)
    files["figure"] = _figure(sweep_dir / "fig8_learning_curves.png", groups)
    return files


def _figure(out: Path, groups: dict[str, dict]) -> Path:
    """Held-out success against frames: per group the mean over seeds and its bootstrap band."""
    from mammrl.evaluation.figures import band_figure

    series = {}
    for name, g in groups.items():
        curves = [c for c in g["curves"] if c]
        if not curves:
            continue
        grid = np.unique(np.concatenate([[f for f, _ in c] for c in curves]))
        ys = np.stack([np.interp(grid, [f for f, _ in c], [v for _, v in c]) for c in curves])
        ci = np.array([bootstrap_ci(list(col), n=2000) for col in ys.T])
        series[f"{name} ({len(curves)} seeds)"] = (grid, ci[:, 0], ci[:, 1], ci[:, 2], g["algo"])
    return band_figure(series, out, "env frames", "held-out success", "learning curves over seeds (Figure 8)")


@command
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mammrl.report", description=__doc__.split("\n\n")[0])
    p.add_argument("sweep_dir", type=Path)
    a = p.parse_args(argv)
    groups = aggregate(a.sweep_dir)
    if not groups:
        raise ValueError(f"no job directories (with config.yaml or .hydra/config.yaml) below {a.sweep_dir}")
    files = write(a.sweep_dir, groups)
    print(files["markdown"].read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
