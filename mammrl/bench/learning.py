"""Learning speed: train each algorithm with a preset for a wall-clock budget, then report
success on the held-out queries against wall time and frames, and planning time per query.

The table's "first >= 95%" column is the target: ``preset=fast algo=sac`` on dual_arm should
reach 95% success on 1,000 held-out queries within 30 minutes on a 2-core CPU;
sac_no_entropy and td3 get the same budget. Runs go to ``<out>/<algo>`` (a normal run
directory each: metrics.csv, checkpoints).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from mammrl.bench.common import print_table

TARGET = 0.95


def _compose(overrides: list[str]):
    from hydra import compose, initialize_config_dir

    from mammrl.paths import conf_dir

    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return compose("config", overrides=overrides)


def curve(run_dir: Path, metric: str = "eval/success_rate") -> list[tuple[int, float, float]]:
    """(frames, wall time s, value) of one metric of a run, from its metrics.csv."""
    from mammrl.training.logger import read_metric

    return [(int(r["frames"]), r["time_s"], r["value"]) for r in read_metric(run_dir, metric)]


def planning_times(run_dir: Path, queries: int = 1000, singles: int = 50, **options) -> tuple[float, float]:
    """Median seconds per query planned one at a time, and seconds per query in one batch, by
    the run's planner, the policy alone (``options`` override its procedure; no fallback
    unless they give one)."""
    from mammrl.planners import PolicyPlanner
    from mammrl.problem import make_query_set

    planner = PolicyPlanner.from_run(run_dir, **{"fallback": None, "shortcut": False, **options})
    qs = make_query_set(planner.scene, queries, seed=123, min_distance=planner.env_config.goal_tolerance)
    planner.plan(qs.start[:1], qs.goal[:1])
    single = statistics.median(
        planner.plan(qs.start[i : i + 1], qs.goal[i : i + 1]).time_s for i in range(singles)
    )
    t = time.perf_counter()
    planner.plan(qs.start, qs.goal)
    return single, (time.perf_counter() - t) / queries


def summarize(run_dir: Path) -> tuple[list[str], dict]:
    """The table row and the raw figures of one finished run directory."""
    from mammrl.agents.checkpoint import load_checkpoint
    from mammrl.planners import PAPER_PROCEDURE

    state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    cfg = state["config"]
    attempts = int(cfg["eval"].get("attempts", 1))
    pts, det = curve(run_dir), curve(run_dir, "eval/success_rate_deterministic")
    cost = curve(run_dir, "eval/path_cost")
    frames, wall, success = pts[-1] if pts else (0, 0.0, float("nan"))
    reach = next(((f, t) for f, t, s in pts if s >= TARGET), None)
    single, batched = planning_times(run_dir)
    _, batched_det = planning_times(run_dir, singles=1, **PAPER_PROCEDURE)
    row = [
        cfg["algo"]["name"],
        f"{success:.3f} ({attempts})",
        f"{det[-1][2]:.3f}" if det else "-",
        f"{cost[-1][2]:.3f}" if cost else "-",
        f"{frames:,}",
        f"{wall:.0f}",
        f"{state['counters']['updates']:,}",
        f"{reach[1]:.0f} s / {reach[0]:,}" if reach else "not reached",
        f"{single * 1e3:.1f}",
        f"{batched * 1e3:.2f}",
        f"{batched_det * 1e3:.2f}",
    ]
    return row, {
        "algo": cfg["algo"]["name"],
        "curve": pts,
        "deterministic": det,
        "single_s": single,
        "batched_s": batched,
    }


def report(run_dirs: list[Path], title: str) -> list[dict]:
    import torch

    rows, figures = [], []
    for d in run_dirs:
        row, fig = summarize(d)
        rows.append(row)
        figures.append(fig)
    print_table(
        title,
        torch.device("cpu"),
        [
            "algo",
            "success (attempts)",
            "success, paper procedure",
            "mean cost (rad)",
            "frames",
            "wall s",
            "updates",
            f"first >= {TARGET:.0%} (time / frames)",
            "plan ms/query (single)",
            "plan ms/query (batch 1,000)",
            "batch, paper procedure",
        ],
        rows,
    )
    for fig in figures:
        print(
            f"\n{fig['algo']}: held-out success against wall time and frames "
            "(planner as configured, then deterministic)"
        )
        det = {f: s for f, _, s in fig["deterministic"]}
        for f, t, s in fig["curve"]:
            print(f"  {t:7.0f} s  {f:>10,} frames  {s:.3f}  {det.get(f, float('nan')):.3f}")
    return figures


def run(algos: list[str], budget_s: float, out: Path, preset: str = "fast", extra: list[str] | None = None):
    """Train each algorithm for ``budget_s`` seconds of wall time, then report them."""
    from mammrl.training.loop import train

    dirs = []
    for algo in algos:
        overrides = [
            f"algo={algo}",
            f"preset={preset}",
            "logger=none",
            f"train.max_wall_time_s={budget_s}",
            "train.max_frames=null",
            *(extra or []),
        ]
        train(_compose(overrides), out / algo)
        dirs.append(out / algo)
    title = f"learning on dual_arm, preset={preset}, {budget_s:.0f} s per algorithm, 1,000 held-out queries"
    return report(dirs, title)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench learning", description=__doc__)
    p.add_argument("--algos", default="sac,sac_no_entropy,td3")
    p.add_argument("--budget", type=float, default=1800.0, help="wall-clock seconds per algorithm")
    p.add_argument("--preset", default="fast")
    p.add_argument("--out", type=Path, default=Path("outputs/bench_learning"))
    p.add_argument(
        "--runs", nargs="+", type=Path, help="report these finished run directories, train nothing"
    )
    p.add_argument("overrides", nargs="*", help="extra Hydra overrides for every run")
    a = p.parse_args(argv)
    if a.runs:
        report(a.runs, "learning: finished runs, 1,000 held-out queries")
    else:
        run(a.algos.split(","), a.budget, a.out, a.preset, a.overrides)
