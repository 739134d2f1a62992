"""``python -m mammrl.report SWEEP_DIR [--baseline GROUP]``: aggregate a sweep's jobs per group.

Jobs and groups come from :mod:`mammrl.evaluation.sweep`: every job directory below
SWEEP_DIR counts, grouped by the swept overrides other than the seed. Two sources:

- training: each finished job's last held-out evaluation (``metrics.csv``: success, path
  cost, frames and updates reached) and its learning curves;
- evaluations: every directory directly below SWEEP_DIR written by ``python -m
  mammrl.evaluate sweep=SWEEP_DIR hydra.run.dir=SWEEP_DIR/<name>`` (its ``planner_*.json``,
  the jobs named ``<group>-seed<seed>``). Per job, on the queries it solved that PRM and the
  reference solved too: path cost, cost as % of PRM's and of the reference's, roughness; over
  all queries: success and the median planning time. Its procedure (the paper's single
  deterministic rollout, or the evaluation's) is read from its config.

Per group: the mean and the interquartile mean (IQM) over its finished seeds, each with a 95%
stratified-bootstrap confidence interval (``rliable``, 10,000 resamples), and the probability
that a seed of one group improves on a seed of another, with its interval: every SAC group
over every other algorithm's, or every group over ``--baseline``. Writes ``report.md``,
``report.csv`` (one row per section, group and metric) and the learning curves with bands over
seeds, ``fig8_learning_curves.png`` (held-out success) and ``fig8_training_success.png``
(the training episodes' success ratio), into SWEEP_DIR. Failed jobs are listed with their
error, unfinished ones by path.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np
import yaml

from mammrl.cli import command
from mammrl.evaluation.sweep import Job, find_jobs
from mammrl.problem.procedure import PAPER
from mammrl.training.logger import read_metric

__all__ = [
    "aggregate",
    "bootstrap_ci",
    "evaluation_metrics",
    "improvements",
    "interval_estimates",
    "main",
    "probability_of_improvement",
]

REPS = 10_000  # bootstrap resamples
#: metric -> (label, format, higher is better): the training section's columns
TRAINING = {
    "success": ("held-out success", ".3f", True),
    "cost": ("path cost (rad)", ".3f", False),
    "frames": ("env frames", ".0f", True),
    "updates": ("updates", ".0f", True),
}
#: the evaluation sections' columns
EVALUATION = {
    "success": ("success", ".3f", True),
    "cost": ("path cost (rad)", ".3f", False),
    "prm": ("cost % of PRM", ".1f", False),
    "reference": ("cost % of reference", ".1f", False),
    "roughness": ("roughness", ".4g", False),
    "common_prm": ("% of PRM, same queries", ".1f", False),
    "common_roughness": ("roughness, same queries", ".4g", False),
    "time_ms": ("planning ms/query", ".2f", False),
}
#: the metrics whose probability of improvement is reported, per section
IMPROVEMENT = {
    "training": ("success", "cost"),
    "evaluation": ("success", "prm", "reference", "roughness", "common_prm", "common_roughness"),
}


def _finite(values: list[float]) -> np.ndarray:
    return np.asarray([v for v in values if not math.isnan(v)], dtype=float)


def _estimates(scores: dict, func, reps: int | None, seed: int):
    """rliable's stratified-bootstrap point estimates and 95% intervals, seeded."""
    import warnings

    from rliable import library as rly

    with warnings.catch_warnings():  # arch's notice that RandomState will give way to Generator
        warnings.simplefilter("ignore", FutureWarning)
        return rly.get_interval_estimates(
            scores, func, reps=reps or REPS, random_state=np.random.RandomState(seed)
        )


def interval_estimates(
    values: list[float], reps: int | None = None, seed: int = 0
) -> dict[str, tuple[float, float, float]]:
    """``{"mean": (point, low, high), "iqm": (...)}`` over the seeds' values (NaN left out):
    the mean and the interquartile mean with their 95% stratified-bootstrap intervals
    (``rliable``, Agarwal et al. 2021); one value is its own interval, none gives NaN."""
    from rliable import metrics

    x = _finite(values)
    if len(x) == 0:
        return dict.fromkeys(("mean", "iqm"), (math.nan, math.nan, math.nan))
    if len(x) == 1 or np.all(x == x[0]):
        return dict.fromkeys(("mean", "iqm"), (float(x[0]),) * 3)

    def both(scores: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_mean(scores), metrics.aggregate_iqm(scores)])

    point, ci = _estimates({"x": x[:, None]}, both, reps, seed)
    return {
        k: (float(point["x"][i]), float(ci["x"][0, i]), float(ci["x"][1, i]))
        for i, k in enumerate(("mean", "iqm"))
    }


def bootstrap_ci(values: list[float], n: int | None = None, seed: int = 0) -> tuple[float, float, float]:
    """(mean, low, high): the mean and its 95% stratified-bootstrap interval (rliable)."""
    return interval_estimates(values, n, seed)["mean"]


def probability_of_improvement(
    x: list[float], y: list[float], higher_is_better: bool = True, reps: int | None = None, seed: int = 0
) -> tuple[float, float, float]:
    """P(a seed of X beats a seed of Y) with its 95% stratified-bootstrap interval (rliable's
    Mann-Whitney statistic, ties counting one half); for a cost, lower beats higher."""
    from rliable import metrics

    a, b = _finite(x), _finite(y)
    if len(a) == 0 or len(b) == 0:
        return math.nan, math.nan, math.nan
    if not higher_is_better:
        a, b = -a, -b
    point, ci = _estimates({"xy": [a[:, None], b[:, None]]}, metrics.probability_of_improvement, reps, seed)
    low, high = np.asarray(ci["xy"], dtype=float).reshape(-1)
    return float(np.asarray(point["xy"]).reshape(-1)[0]), float(low), float(high)


# --- sources ---------------------------------------------------------------------------


def _series(job: Path, metric: str) -> list[tuple[int, float]]:
    if not (job / "metrics.csv").is_file():
        return []
    return [(int(r["frames"]), r["value"]) for r in read_metric(job, metric)]


def _training_values(job: Job) -> dict[str, float]:
    """The job's last held-out evaluation during training, and how far it got."""
    success = read_metric(job.path, "eval/success_rate") if (job.path / "metrics.csv").is_file() else []
    cost = _series(job.path, "eval/path_cost")
    last = success[-1] if success else None
    return {
        "success": last["value"] if last else math.nan,
        "cost": cost[-1][1] if cost else math.nan,
        "frames": last["frames"] if last else math.nan,
        "updates": last["updates"] if last else math.nan,
    }


def _read_planner(path: Path) -> dict[str, np.ndarray]:
    rows = json.loads(path.read_text())["queries"]

    def column(key: str) -> np.ndarray:
        return np.array([math.nan if r[key] is None else float(r[key]) for r in rows])

    return {
        "success": np.array([bool(r["success"]) for r in rows]),
        "cost": column("cost"),
        "roughness": column("roughness"),
        "time_s": column("time_s"),
    }


def evaluation_metrics(
    planner: dict[str, np.ndarray],
    prm: dict[str, np.ndarray],
    reference: dict[str, np.ndarray] | None,
    common: np.ndarray | None = None,
) -> dict[str, float]:
    """One planner's figures in one evaluation: success and median planning time over all
    queries; cost, roughness and cost as % of PRM's and of the reference's (ratio of the
    means) over the queries this planner, PRM and the reference all solved; and cost as %
    of PRM's and roughness over ``common`` (bool, the queries every planner of the
    evaluation solved: the same queries for every row)."""
    rows = planner["success"] & prm["success"]
    if reference is not None:
        rows &= reference["success"]

    def mean(x: np.ndarray, on: np.ndarray) -> float:
        return float(np.mean(x[on])) if on.any() else math.nan

    cost = mean(planner["cost"], rows)
    common = rows if common is None else common
    return {
        "success": float(np.mean(planner["success"])),
        "cost": cost,
        "prm": 100.0 * cost / mean(prm["cost"], rows),
        "reference": 100.0 * cost / mean(reference["cost"], rows) if reference is not None else math.nan,
        "roughness": mean(planner["roughness"], rows),
        "common_prm": 100.0 * mean(planner["cost"], common) / mean(prm["cost"], common),
        "common_roughness": mean(planner["roughness"], common),
        "time_ms": float(np.median(planner["time_s"]) * 1e3),
        "queries": float(rows.sum()),
    }


def _procedure(config: dict) -> str:
    """The learned planners' procedure an evaluation used, in words."""
    attempts = config.get("attempts")
    fa, em = config.get("final_approach"), config.get("exact_moves")
    given = {"attempts": attempts, "final_approach": fa, "exact_moves": em}
    if given == PAPER.as_options(given):
        return "the paper's procedure (one deterministic rollout)"
    return f"the evaluation's procedure (attempts={attempts}, final_approach={fa}, exact_moves={em})"


def _evaluations(sweep_dir: Path) -> dict[str, dict]:
    """name -> {"procedure", "queries", "planners": name -> columns} for each evaluation
    directory directly below the sweep (one with planner_prm.json)."""
    out = {}
    for d in sorted(p for p in Path(sweep_dir).iterdir() if (p / "planner_prm.json").is_file()):
        cfg_file = next((f for f in (d / "config.yaml", d / ".hydra" / "config.yaml") if f.is_file()), None)
        config = yaml.safe_load(cfg_file.read_text()) if cfg_file else {}
        planners = {
            f.stem.removeprefix("planner_"): _read_planner(f) for f in sorted(d.glob("planner_*.json"))
        }
        out[d.name] = {
            "procedure": _procedure(config or {}),
            "queries": len(planners["prm"]["success"]),
            "planners": planners,
            "common": np.all([p["success"] for p in planners.values()], axis=0),
        }
    return out


# --- aggregation -----------------------------------------------------------------------


def _stats(values: dict[str, list[float]]) -> dict[str, dict[str, tuple[float, float, float]]]:
    return {k: interval_estimates(v) for k, v in values.items()}


def aggregate(sweep_dir: Path) -> dict[str, dict]:
    """group name -> ``algo``, ``jobs`` (every :class:`~mammrl.evaluation.sweep.Job`),
    ``training`` (metric -> the finished seeds' values), ``curves`` (metric -> one series per
    seed), ``evaluations`` (evaluation name -> metric -> the seeds' values) and ``stats``
    (section -> metric -> {"mean", "iqm"} -> (point, low, high)), where a section is
    "training" or an evaluation's name."""
    return report(sweep_dir)["groups"]


def report(sweep_dir: Path) -> dict:
    """``{"groups": ..., "evaluations": name -> {"procedure", "queries", "fixed": planner ->
    metrics}}``: the groups as :func:`aggregate` says, and each evaluation's planners that are
    not sweep jobs (PRM, the reference) with their metrics."""
    jobs = find_jobs(sweep_dir)  # first: it names a missing sweep directory
    evaluations = _evaluations(sweep_dir)
    groups: dict[str, dict] = {}
    for job in jobs:
        g = groups.setdefault(
            job.group,
            {
                "algo": job.algo,
                "jobs": [],
                "training": {k: [] for k in TRAINING},
                "curves": {},
                "evaluations": {},
            },
        )
        g["jobs"].append(job)
        if job.status != "finished":
            continue
        for k, v in _training_values(job).items():
            g["training"][k].append(v)
        for metric in ("eval/success_rate", "train/success_ratio"):
            g["curves"].setdefault(metric, []).append(_series(job.path, metric))
        for name, ev in evaluations.items():
            planners = ev["planners"]
            values = g["evaluations"].setdefault(name, {k: [] for k in EVALUATION})
            row = (
                evaluation_metrics(
                    planners[job.name], planners["prm"], planners.get("reference"), ev["common"]
                )
                if job.name in planners
                else dict.fromkeys(EVALUATION, math.nan)
            )
            for k in EVALUATION:
                values[k].append(row[k])
    for g in groups.values():
        g["stats"] = {"training": _stats(g["training"])}
        g["stats"].update({name: _stats(values) for name, values in g["evaluations"].items()})
    fixed = {}
    names = {j.name for j in jobs}
    for name, ev in evaluations.items():
        planners = ev["planners"]
        fixed[name] = {
            "procedure": ev["procedure"],
            "queries": ev["queries"],
            "common": ev["common"],
            "fixed": {
                p: evaluation_metrics(cols, planners["prm"], planners.get("reference"), ev["common"])
                for p, cols in planners.items()
                if p not in names
            },
        }
    return {"groups": groups, "evaluations": fixed}


def _pairs(groups: dict[str, dict], baseline: str | None) -> list[tuple[str, str]]:
    if baseline is not None:
        if baseline not in groups:
            raise ValueError(
                f"--baseline {baseline!r} is not a group of this sweep; its groups: {sorted(groups)}"
            )
        return [(a, baseline) for a in groups if a != baseline]
    return [
        (a, b) for a in groups for b in groups if groups[a]["algo"] == "sac" and groups[b]["algo"] != "sac"
    ]


def improvements(
    groups: dict[str, dict], baseline: str | None = None
) -> dict[str, dict[tuple[str, str], dict[str, tuple[float, float, float]]]]:
    """section -> (group, over group) -> metric -> probability of improvement [95% CI]: every
    SAC group over every group of another algorithm, or every group over ``baseline``."""
    pairs = _pairs(groups, baseline)
    sections = {"training": (TRAINING, "training")}
    for g in groups.values():
        sections.update({name: (EVALUATION, "evaluation") for name in g["evaluations"]})

    def values(group: str, section: str, metric: str) -> list[float]:
        g = groups[group]  # a group without a finished seed has no evaluation values
        return (
            g["training"][metric]
            if section == "training"
            else g["evaluations"].get(section, {}).get(metric, [])
        )

    out: dict = {}
    for section, (columns, kind) in sections.items():
        out[section] = {
            (a, b): {
                m: probability_of_improvement(values(a, section, m), values(b, section, m), columns[m][2])
                for m in IMPROVEMENT[kind]
            }
            for a, b in pairs
        }
    return out


# --- output ----------------------------------------------------------------------------


def _fmt(stat: tuple[float, float, float], spec: str) -> str:
    mean, lo, hi = stat
    return "-" if math.isnan(mean) else f"{mean:{spec}} [{lo:{spec}}, {hi:{spec}}]"


def _value(x: float, spec: str) -> str:
    return "-" if math.isnan(x) else f"{x:{spec}}"


def _section_table(groups: dict[str, dict], section: str, columns: dict) -> list[str]:
    head = "| group | seeds | " + " | ".join(f"{label} | IQM" for label, _, _ in columns.values()) + " |"
    lines = [head, "|" + "---|" * (2 + 2 * len(columns))]
    for name, g in groups.items():
        if section not in g["stats"]:
            continue
        done = sum(j.status == "finished" for j in g["jobs"])
        s = g["stats"][section]
        cells = [
            f"{_fmt(s[k]['mean'], spec)} | {_fmt(s[k]['iqm'], spec)}" for k, (_, spec, _) in columns.items()
        ]
        lines.append(f"| {name} | {done}/{len(g['jobs'])} | " + " | ".join(cells) + " |")
    return lines


def write(sweep_dir: Path, result: dict, baseline: str | None = None) -> dict[str, Path]:
    """report.md, report.csv and the two learning-curve figures, into ``sweep_dir``."""
    sweep_dir = Path(sweep_dir)
    groups = result["groups"]
    better = improvements(groups, baseline)
    lines = [
        f"# Sweep {sweep_dir}",
        "",
        "Mean and interquartile mean (IQM) over the finished seeds of each group, each with its "
        "95% stratified-bootstrap interval [low, high] (rliable, "
        f"{REPS:,} resamples).",
        "",
        "## Training: the last held-out evaluation of each run",
        "",
        *_section_table(groups, "training", TRAINING),
    ]
    csv_rows = [
        ["section", "group", "algo", "metric", "seeds", "mean", "low", "high", "iqm", "iqm_low", "iqm_high"]
    ]
    for section, ev in [("training", None), *result["evaluations"].items()]:
        columns = TRAINING if section == "training" else EVALUATION
        if ev is not None:
            lines += [
                "",
                f"## Evaluation `{section}`: {ev['queries']} queries, {ev['procedure']}",
                "",
                "Cost, roughness and the percentages: over the queries the run, PRM and the reference "
                "all solved (ratio of the mean costs); 'same queries': over the "
                f"{int(ev['common'].sum())} queries every planner of the evaluation solved; success "
                "and planning time: over all queries.",
                "",
                *_section_table(groups, section, columns),
            ]
            for p, m in ev["fixed"].items():
                cells = " | ".join(f"{_value(m[k], spec)} | -" for k, (_, spec, _) in columns.items())
                lines.append(f"| {p} | - | {cells} |")
        for name, g in groups.items():
            if section not in g["stats"]:
                continue
            n = sum(j.status == "finished" for j in g["jobs"])
            for k, est in g["stats"][section].items():
                csv_rows.append(
                    [section, name, g["algo"], k, str(n), *(f"{v:.6g}" for v in (*est["mean"], *est["iqm"]))]
                )
        if section in better:
            metrics = IMPROVEMENT["training" if section == "training" else "evaluation"]
            lines += [
                "",
                f"Probability of improvement [95% CI] ({section}): a seed of the group beats a seed of "
                "the other (higher success, lower cost, % and roughness).",
                "",
                "| group | over | " + " | ".join(columns[m][0] for m in metrics) + " |",
                "|" + "---|" * (2 + len(metrics)),
            ]
            for (a, b), p in better[section].items():
                lines.append(f"| {a} | {b} | " + " | ".join(_fmt(p[m], ".2f") for m in metrics) + " |")
                for m in metrics:
                    csv_rows.append(
                        [
                            section,
                            f"{a} over {b}",
                            "",
                            f"improvement/{m}",
                            "",
                            *(f"{v:.6g}" for v in p[m]),
                            "",
                            "",
                            "",
                        ]
                    )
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
        csv.writer(f).writerows(csv_rows)
    files["figure"] = _figure(
        sweep_dir / "fig8_learning_curves.png", groups, "eval/success_rate", "held-out success"
    )
    files["training_figure"] = _figure(
        sweep_dir / "fig8_training_success.png",
        groups,
        "train/success_ratio",
        "training episodes' success ratio",
    )
    return files


def _figure(out: Path, groups: dict[str, dict], metric: str, ylabel: str) -> Path:
    """``metric`` against frames: per group the mean over seeds and its bootstrap band."""
    from mammrl.evaluation.figures import band_figure

    series = {}
    for name, g in groups.items():
        curves = [c for c in g["curves"].get(metric, []) if c]
        if not curves:
            continue
        grid = np.unique(np.concatenate([[f for f, _ in c] for c in curves]))
        grid = grid[grid <= min(c[-1][0] for c in curves)]  # where every seed has a value
        ys = np.stack([np.interp(grid, [f for f, _ in c], [v for _, v in c]) for c in curves])
        ci = np.array([bootstrap_ci(list(col), n=REPS // 5) for col in ys.T])  # a band of the mean
        series[f"{name} ({len(curves)} seeds)"] = (grid, ci[:, 0], ci[:, 1], ci[:, 2], g["algo"])
    return band_figure(series, out, "env frames", ylabel, f"{ylabel} over seeds (Figure 8)")


@command
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mammrl.report", description=__doc__.split("\n\n")[0])
    p.add_argument("sweep_dir", type=Path)
    p.add_argument(
        "--baseline",
        default=None,
        help="a group: the probability that each other group improves on it "
        "(default: every SAC group over every other algorithm's)",
    )
    a = p.parse_args(argv)
    result = report(a.sweep_dir)
    if not result["groups"]:
        raise ValueError(f"no job directories (with config.yaml or .hydra/config.yaml) below {a.sweep_dir}")
    files = write(a.sweep_dir, result, a.baseline)
    print(files["markdown"].read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
