"""``python -m mammrl.report SWEEP_DIR``: aggregate a sweep's jobs per algorithm.

Every job directory below SWEEP_DIR (one with ``config.yaml`` and ``metrics.csv``) is one
seed of one algorithm. Per algorithm: the mean over seeds and a 95% bootstrap confidence
interval (percentile, 10,000 resamples) of the final held-out success, path cost and cost
relative to PRM, the latter from the sweep's evaluation against PRM on one query set
(``python -m mammrl.evaluate sweep=SWEEP_DIR hydra.run.dir=SWEEP_DIR/evaluate``, whose
``table3.csv`` names each job ``<algo>-seed<seed>``).
Writes ``report.md``, ``report.csv`` and ``fig8_learning_curves.png`` (success against
frames, mean and band over seeds) into SWEEP_DIR. Unfinished jobs (no done.json) are listed.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np
import yaml

from mammrl.training.logger import read_metric

__all__ = ["aggregate", "bootstrap_ci", "find_jobs", "main"]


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


def find_jobs(sweep_dir: Path) -> list[Path]:
    return sorted(
        p.parent for p in Path(sweep_dir).rglob("metrics.csv") if (p.parent / "config.yaml").is_file()
    )


def _series(job: Path, metric: str) -> list[tuple[int, float]]:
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
    groups: dict[str, dict] = {}
    prm = _prm_percents(sweep_dir)
    for job in find_jobs(sweep_dir):
        cfg = yaml.safe_load((job / "config.yaml").read_text())
        if "algo" not in cfg:  # e.g. the evaluation's own run directory
            continue
        algo = cfg["algo"]["name"]
        g = groups.setdefault(
            algo, {"jobs": [], "unfinished": [], "success": [], "cost": [], "prm": [], "curves": []}
        )
        g["jobs"].append(job)
        if not (job / "done.json").is_file():
            g["unfinished"].append(job)
            continue
        success, cost = _series(job, "eval/success_rate"), _series(job, "eval/path_cost")
        g["success"].append(success[-1][1] if success else math.nan)
        g["cost"].append(cost[-1][1] if cost else math.nan)
        g["prm"].append(prm.get(f"{algo}-seed{cfg['seed']}", math.nan))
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
        f"Sweep {sweep_dir}: mean [95% bootstrap CI] over seeds",
        "",
        "| algo | seeds finished | success | path cost (rad) | cost % of PRM |",
        "|---|---|---|---|---|",
    ]
    rows = [
        [
            "algo",
            "seeds",
            "success_mean",
            "success_lo",
            "success_hi",
            "cost_mean",
            "cost_lo",
            "cost_hi",
            "prm_percent_mean",
            "prm_percent_lo",
            "prm_percent_hi",
        ]
    ]
    for algo, g in groups.items():
        s = g["stats"]
        done = len(g["jobs"]) - len(g["unfinished"])
        lines.append(
            f"| {algo} | {done}/{len(g['jobs'])} | {_fmt(s['success'], '.3f')} | {_fmt(s['cost'], '.3f')} "
            f"| {_fmt(s['prm'], '.1f')} |"
        )
        rows.append([algo, str(done), *(f"{v:.6g}" for k in ("success", "cost", "prm") for v in s[k])])
    unfinished = [str(j) for g in groups.values() for j in g["unfinished"]]
    if unfinished:
        lines += ["", "Unfinished jobs (no done.json): " + ", ".join(unfinished)]
    files = {"markdown": sweep_dir / "report.md", "csv": sweep_dir / "report.csv"}
    files["markdown"].write_text("\n".join(lines) + "\n")
    files["csv"].write_text("\n".join(",".join(r) for r in rows) + "\n")
    files["figure"] = _figure(sweep_dir / "fig8_learning_curves.png", groups)
    return files


def _figure(out: Path, groups: dict[str, dict]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mammrl.evaluation.figures import COLORS

    fig, ax = plt.subplots(figsize=(7, 4))
    for algo, g in groups.items():
        curves = [c for c in g["curves"] if c]
        if not curves:
            continue
        grid = np.unique(np.concatenate([[f for f, _ in c] for c in curves]))
        ys = np.stack([np.interp(grid, [f for f, _ in c], [v for _, v in c]) for c in curves])
        ci = np.array([bootstrap_ci(list(col), n=2000) for col in ys.T])
        ax.plot(grid, ci[:, 0], color=COLORS.get(algo), lw=2, label=f"{algo} ({len(curves)} seeds)")
        ax.fill_between(grid, ci[:, 1], ci[:, 2], color=COLORS.get(algo), alpha=0.2)
    ax.set_xlabel("env frames")
    ax.set_ylabel("held-out success")
    ax.set_title("learning curves over seeds (Figure 8)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mammrl.report", description=__doc__.split("\n\n")[0])
    p.add_argument("sweep_dir", type=Path)
    a = p.parse_args(argv)
    if not a.sweep_dir.is_dir():
        p.error(f"sweep directory {str(a.sweep_dir)!r} does not exist")
    groups = aggregate(a.sweep_dir)
    if not groups:
        p.error(f"no job directories (config.yaml + metrics.csv) below {a.sweep_dir}")
    files = write(a.sweep_dir, groups)
    print(files["markdown"].read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
