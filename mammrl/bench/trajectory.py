"""Timed trajectories of every planner's paths (``mammrl.trajectory``, docs/trajectories.md).

Plans the evaluation's held-out queries (the evaluation stream of the seed) with PRM, the
near-optimal reference and, with ``--run``, the learned planner (its paths raw and
shortcut), then times every validated path with both methods of
:func:`~mammrl.trajectory.retime` and checks each trajectory (``check_trajectory``): samples
beyond a velocity or acceleration limit by more than 1%, samples or motions between samples
in collision, ends not at rest. ``spline`` is compared with ``segments`` (rest at every
waypoint, the baseline) in the same run: retime milliseconds per path (median), and mean
execution time over each method's timed paths, its ratio over the paths both timed.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from mammrl.bench.common import print_table
from mammrl.envs import EnvConfig
from mammrl.evaluation.core import evaluate_planners
from mammrl.planners import PolicyPlanner, make_prm, make_reference
from mammrl.planners.prm import DEFAULT_CACHE_DIR
from mammrl.problem import make_query_set
from mammrl.scene import load_scene
from mammrl.trajectory import METHODS, TrajectoryError, check_trajectory, retime

VIOLATIONS = ("velocity", "acceleration", "collision", "not_at_rest")


def run(
    scene_name: str = "dual_arm",
    run_dir: str | None = None,
    queries: int = 100,
    seed: int = 0,
    n_samples: int = 35_000,
    cache_dir: str | None = DEFAULT_CACHE_DIR,
    figure: str | None = None,
    roadmaps: bool = True,
) -> dict[tuple[str, str], dict[str, float]]:
    planners: dict = {}
    if run_dir:
        learned = PolicyPlanner.from_run(run_dir, fallback=None, shortcut=False)  # the policy's own paths
        scene = learned.scene
        planners["learned"] = learned
        planners["learned+shortcut"] = learned.variant(scene, shortcut=True)
        # the planner as a user runs it (from_run): its procedure and the fallback
        planners["learned+fallback"] = PolicyPlanner.from_run(run_dir)
    elif not roadmaps:
        raise ValueError("without --run and without the roadmaps there is no planner to time")
    else:
        scene = load_scene(scene_name)
    qs = make_query_set(scene, queries, seed, EnvConfig.from_file().goal_tolerance)
    if roadmaps:
        planners["prm"] = make_prm(scene, {"n_samples": n_samples}, cache_dir)
        planners["reference"] = make_reference(scene, {"n_samples": n_samples}, cache_dir)
    ev = evaluate_planners(planners, scene, qs, batched=True)
    out, rows, durations = {}, [], {}
    for name, record in ev.records.items():
        paths = [p for p in record.paths if p is not None]
        for method in METHODS:
            times, counts, untimed, repaired, fell_back = [], dict.fromkeys(VIOLATIONS, 0), 0, 0, 0
            durations[name, method] = np.full(len(paths), np.nan)
            for i, p in enumerate(paths):
                t0 = time.perf_counter()
                try:
                    traj = retime(scene, p, method=method)
                except TrajectoryError:
                    untimed += 1
                    continue
                times.append(time.perf_counter() - t0)
                durations[name, method][i] = traj.duration
                repaired += traj.repairs > 0
                fell_back += method == "spline" and traj.method == "segments"
                for key, n in check_trajectory(scene, traj).items():
                    counts[key] += n
            out[name, method] = {
                "paths": len(paths),
                "retime_ms_median": 1e3 * float(np.median(times)) if times else float("nan"),
                "execution_s": float(np.nanmean(durations[name, method])) if times else float("nan"),
                "repaired": repaired,
                "fell_back": fell_back,
                "untimed": untimed,
                **counts,
            }
    for name in ev.records:
        base = out[name, "segments"]
        both = np.isfinite(durations[name, "spline"]) & np.isfinite(durations[name, "segments"])
        for method in METHODS:
            r = out[name, method]
            own, seg = durations[name, method][both], durations[name, "segments"][both]
            r["execution_ratio"] = float(own.mean() / seg.mean()) if both.any() else float("nan")
            rows.append(
                [
                    name,
                    method,
                    str(r["paths"]),
                    f"{r['retime_ms_median']:.1f}",
                    f"{r['retime_ms_median'] / base['retime_ms_median']:.2f}",
                    f"{r['execution_s']:.3f}",
                    f"{r['execution_ratio']:.3f}",
                    f"{r['repaired']} / {r['fell_back']}",
                    str(r["untimed"]),
                    " / ".join(str(r[k]) for k in VIOLATIONS),
                ]
            )
    head = ["planner", "method", "paths", "retime ms (median)", "x segments", "execution s (mean)"]
    head += ["x segments", "repaired / fell back", "untimed", "violations: v / a / collision / rest"]
    title = (
        f"timed trajectories on {scene.name}, {queries} queries (seed {seed}): every validated path, "
        "both retime methods; 'untimed': the path's motion touches an obstacle between the "
        "validation's check points"
    )
    print_table(title, torch.device("cpu"), head, rows)
    if figure:
        _figure(scene, ev, figure)
    return out


def _figure(scene, ev, out: str) -> None:
    """Both methods on the path with the most waypoints among the first ten queries, of the
    first planner with one that both methods time."""
    from mammrl.evaluation.figures import trajectory_figure
    from mammrl.trajectory import ros_joint_names

    for name, record in ev.records.items():
        solved = [i for i, p in enumerate(record.paths[:10]) if p is not None]
        for i in sorted(solved, key=lambda k: -len(record.paths[k])):
            try:
                trajs = {m: retime(scene, record.paths[i], method=m) for m in METHODS}
            except TrajectoryError:
                continue
            v, a = (x.double().cpu().numpy() for x in (scene.velocity_limits, scene.acceleration_limits))
            title = (
                f"{scene.name}, query {i}: the {name} path ({len(record.paths[i])} waypoints) timed two ways"
            )
            print(f"figure: {trajectory_figure(trajs, ros_joint_names(scene), v, a, out, title)}")
            return
    print("figure: no path of the first ten queries could be timed both ways; none drawn")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench trajectory", description=__doc__)
    p.add_argument("--scene", default="dual_arm", help="without --run: the scene of PRM and the reference")
    p.add_argument("--run", help="a training run directory: its learned planner too (on its scene)")
    p.add_argument("--queries", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--samples", type=int, default=35_000, help="PRM and reference roadmap samples")
    p.add_argument("--figure", help="also draw one path's trajectories (both methods) to this PNG")
    p.add_argument("--no-roadmaps", action="store_true", help="leave out PRM and the reference (needs --run)")
    a = p.parse_args(argv)
    if a.no_roadmaps and not a.run:
        p.error("--no-roadmaps leaves no planner without --run")
    run(a.scene, a.run, a.queries, a.seed, a.samples, figure=a.figure, roadmaps=not a.no_roadmaps)
