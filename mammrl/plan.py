"""``python -m mammrl.plan RUN_DIR (--start Q --goal Q | --queries FILE.npz) [--out PATH.json]``

Plans with a trained run's actor and prints (or writes) the result as JSON:
``{"run": ..., "time_s": ..., "queries": [{"start", "goal", "success", "cost", "reason",
"path": [[q...], ...] or null}, ...]}``; costs are joint-space lengths in radians. The exit
status is 0 when every query was solved and 1 when some was not (the JSON is written either
way); bad input (a query of the wrong length, NaN, outside the limits or in collision, a bad
query file, a missing or corrupted run) is one line ``error: <message>`` and status 2.

On a scene with randomised obstacles (``dual_arm_layouts``) each query plans in a layout:
the query file's ``obstacles`` array, or ``--obstacles`` (K x 9 numbers: per randomised
obstacle centre xyz, size xyz, rpy) for all; without either, the nominal layout. A layout
outside the trained distribution is an error unless ``--allow-outside`` (then flagged as
``"outside": true``). Each query's JSON then has its ``obstacles``.

``--trajectory T.json`` also times every path (``mammrl.trajectory.retime``, ``--dt``,
``--method``) and writes ROS 2 ``trajectory_msgs/JointTrajectory`` data: one for the
virtual arm (joints ``<arm>_joint<k>``), or with ``--per-arm`` one per arm (joints
``joint1`` ...); ``--trajectory-csv T.csv`` writes the same samples as CSV. A path that
cannot be timed (its motion touches an obstacle between the validation's check points) is
``null`` with its reason there, and the exit status is 1.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from mammrl.cli import EXIT_FAILED, command, vector

os.environ.setdefault("MUJOCO_GL", "disable")


@command
def main(argv: list[str] | None = None) -> int:
    import torch

    from mammrl.envs import QuerySet
    from mammrl.planners import PolicyPlanner

    p = argparse.ArgumentParser(prog="python -m mammrl.plan", description=__doc__.split("\n\n")[1])
    p.add_argument("run", help="a training run directory or a checkpoint file")
    p.add_argument("--start", type=vector, help="start configuration, dof numbers")
    p.add_argument("--goal", type=vector, help="goal configuration, dof numbers")
    p.add_argument("--queries", type=Path, help="an .npz with arrays start and goal, (B, dof)")
    p.add_argument(
        "--obstacles",
        type=vector,
        help="a layout for every query: K x 9 numbers (scenes with randomised obstacles)",
    )
    p.add_argument(
        "--allow-outside",
        action="store_true",
        help="plan in a layout outside the trained distribution (flagged)",
    )
    p.add_argument("--out", type=Path, help="write the JSON here instead of printing it")
    p.add_argument(
        "--trajectory", type=Path, help="also write timed trajectories (ROS 2 JointTrajectory JSON)"
    )
    p.add_argument(
        "--trajectory-csv", type=Path, help="also write timed trajectories as CSV (a query column)"
    )
    p.add_argument(
        "--per-arm", action="store_true", help="one JointTrajectory per arm instead of the virtual arm"
    )
    p.add_argument("--dt", type=float, default=0.01, help="trajectory sample period, s (default 0.01)")
    p.add_argument(
        "--method", choices=["spline", "segments"], default="spline", help="mammrl.trajectory.retime"
    )
    p.add_argument("--device", default="cpu")
    a = p.parse_args(argv)
    if (a.queries is None) == (a.start is None or a.goal is None):
        p.error("give either --start and --goal, or --queries")
    if not (math.isfinite(a.dt) and a.dt > 0):
        raise ValueError(f"--dt {a.dt} must be a positive number of seconds")

    planner = PolicyPlanner.from_run(a.run, device=a.device)
    obstacles = None
    if a.queries is not None:
        qs = QuerySet.load(a.queries, planner.scene, allow_outside=a.allow_outside)
        start, goal, obstacles = qs.start, qs.goal, qs.obstacles
        if obstacles is not None and a.obstacles is not None:
            raise ValueError(f"--obstacles: the query file {a.queries} gives each query's layout already")
    else:
        start, goal = a.start, a.goal  # (dof,): an error names the length the user typed
    if a.obstacles is not None:
        space = planner.scene.layouts
        if space is None:
            raise ValueError(f"--obstacles: scene {planner.scene.name!r} has no randomised obstacles")
        if len(a.obstacles) != 9 * space.shape[0]:
            raise ValueError(
                f"--obstacles must be {9 * space.shape[0]} numbers (9 per randomised obstacle "
                f"{space.names}: centre xyz, size xyz, rpy), got {len(a.obstacles)}"
            )
        obstacles = torch.tensor(a.obstacles, dtype=torch.float64).reshape(space.shape)
    result = planner.plan(start, goal, obstacles=obstacles, allow_outside=a.allow_outside)
    starts, goals = (
        torch.as_tensor(x, dtype=torch.float64).reshape(len(result.success), -1).tolist()
        for x in (start, goal)
    )
    rows = [
        {
            "start": starts[i],
            "goal": goals[i],
            "success": bool(result.success[i]),
            "cost": None if math.isinf(result.cost[i]) else float(result.cost[i]),
            "reason": result.reason[i],
            "path": None if result.paths[i] is None else result.paths[i].tolist(),
        }
        for i in range(len(result.success))
    ]
    if result.outside is not None:  # each query's layout, as planned
        layouts, _ = planner.scene.layouts.check(
            planner.scene.layouts.nominal if obstacles is None else obstacles, allow_outside=True
        )
        for i, row in enumerate(rows):
            row["obstacles"] = layouts[i if len(layouts) > 1 else 0].tolist()
            row["outside"] = bool(result.outside[i])
    text = json.dumps({"run": str(a.run), "time_s": result.time_s, "queries": rows}, indent=1)
    if a.out:
        a.out.write_text(text)
    else:
        print(text)
    scenes = [planner.scene] * len(rows)  # where each path is timed: its own layout's scene
    if result.outside is not None:
        from mammrl.planners.layouts import LayoutScenes

        fixed = LayoutScenes(planner.scene)
        scenes = [fixed[row["obstacles"]] for row in rows]
    timed = (
        _write_trajectories(planner.scene, result.paths, a, scenes)
        if a.trajectory or a.trajectory_csv
        else True
    )
    return 0 if result.success.all() and timed else EXIT_FAILED


def _write_trajectories(scene, paths, a: argparse.Namespace, scenes: list) -> bool:
    """Time every found path (mammrl.trajectory) in its own query's scene (``scenes``: its
    layout's, on a scene with randomised obstacles) and write the files the flags asked for; a
    path that cannot be timed gets ``null`` and its reason. True when every path was timed."""
    from mammrl.trajectory import TrajectoryError, retime, trajectory_file

    trajs, reasons = [], []
    for p, own in zip(paths, scenes, strict=True):
        try:
            trajs.append(None if p is None else retime(own, p, dt=a.dt, method=a.method))
            reasons.append("")  # trajectory_file says "no path" where there is none
        except TrajectoryError as e:
            trajs.append(None)
            reasons.append(str(e))
            print(f"warning: a path could not be timed: {e}", file=sys.stderr)
    if a.trajectory:
        data = trajectory_file(scene, trajs, a.per_arm, reasons=reasons, dt=a.dt, method=a.method)
        a.trajectory.write_text(json.dumps(data, indent=1))
    if a.trajectory_csv:
        a.trajectory_csv.unlink(missing_ok=True)
        for i, t in enumerate(trajs):
            if t is not None:
                t.write_csv(a.trajectory_csv, scene, query=i, append=True)
    return all(t is not None for t, p in zip(trajs, paths, strict=True) if p is not None)


if __name__ == "__main__":
    sys.exit(main())
