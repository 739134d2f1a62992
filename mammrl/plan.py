"""``python -m mammrl.plan RUN_DIR (--start Q --goal Q | --queries FILE.npz) [--out PATH.json]``

Plans with a trained run's actor and prints (or writes) the result as JSON:
``{"run": ..., "time_s": ..., "queries": [{"start", "goal", "success", "cost", "reason",
"planner", "path": [[q...], ...] or null}, ...]}``; costs are joint-space lengths in radians.
A query no learned rollout solves goes to OMPL's RRT-Connect (``--fallback``, default
``rrt_connect``; ``none``: off) within ``--fallback-time-limit`` seconds (default 1);
``planner`` says who answered: ``learned``, the fallback's name, or ``""`` (no path). Learned
paths are shortcut (``--no-shortcut``: the rollouts' own paths; among moving obstacles a plan
is the policy's timed steps, never shortcut). The exit
status is 0 when every query was solved and 1 when some was not (the JSON is written either
way); bad input (a query of the wrong length, NaN, outside the limits or in collision, a bad
query file, a missing or corrupted run, an output path that cannot be written, an option
that does not apply) is one line ``error: <message>`` and status 2, found before anything is
planned, and nothing is written.

On a scene with randomised obstacles (``dual_arm_layouts``) each query plans in a layout:
the query file's ``obstacles`` array, or ``--obstacles`` (K x 9 numbers: per randomised
obstacle centre xyz, size xyz, rpy), which sets the layout for ``--start``/``--goal`` and for
every query of a file without an ``obstacles`` array (a file with one and ``--obstacles``
is an error: two layouts for one query); ``--start``/``--goal`` without ``--obstacles`` plan
in the nominal layout. A layout outside the trained distribution is an error unless
``--allow-outside`` (then flagged as ``"outside": true``; on a scene without randomised
obstacles the option is an error). Each query's JSON then has its ``obstacles``.

``--scene`` plans another scene (a name or a scene file) with the run's weights: a run of
``network.arch=arms`` plans any number of arms of its arm type (with
``network.obstacle_tokens``, reading the scene's boxes too); weights that do not fit the
scene are an error naming what does not fit. Weights trained on a family of cells
(``scene=workcells``) refuse a scene outside the family, naming what is out of range, unless
``--allow-outside``; the JSON's ``outside_family`` then lists it.

Among moving obstacles (a run on ``dual_arm_moving``) the run plans with
:class:`~mammrl.planners.moving.TimedPolicyPlanner` from t = 0: a query file's ``phase``
array, or ``--phase`` (one number per layout row, rad) for ``--start``/``--goal`` (default:
each range's low end), gives where the obstacles are on their paths; each query's JSON has
the plan's ``times`` (s, one per waypoint) and ``phase``; there is no fallback (``--fallback``
is refused unless ``none``), and ``--trajectory`` keeps each plan on its own clock
(``mammrl.trajectory.timed_trajectory``).

``--trajectory T.json`` also times every path (``mammrl.trajectory.retime``, ``--dt``,
``--method``) and writes ROS 2 ``trajectory_msgs/JointTrajectory`` data: one for the
virtual arm (joints ``<arm>_joint<k>``), or with ``--per-arm`` one per arm (joints
``joint1`` ...; only with ``--trajectory``); ``--trajectory-csv T.csv`` writes the same
samples as CSV (always with its header, so a file where nothing was timed is an empty
table). A query whose start is its goal is solved at cost 0 and its trajectory is one
sample at rest. A path that cannot be timed (its motion touches an obstacle between the
validation's check points) is ``null`` with its reason there, and the exit status is 1.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import zipfile
from pathlib import Path

from mammrl.cli import EXIT_FAILED, command, vector

os.environ.setdefault("MUJOCO_GL", "disable")


def _parser() -> argparse.ArgumentParser:
    """The command line's options."""
    from mammrl.problem.procedure import DEFAULT_FALLBACK, FALLBACK_TIME_LIMIT

    p = argparse.ArgumentParser(prog="python -m mammrl.plan", description=__doc__.split("\n\n")[1])
    p.add_argument("run", help="a training run directory or a checkpoint file")
    p.add_argument("--start", type=vector, help="start configuration, dof numbers")
    p.add_argument("--goal", type=vector, help="goal configuration, dof numbers")
    p.add_argument("--queries", type=Path, help="an .npz with arrays start and goal, (B, dof)")
    p.add_argument(
        "--scene",
        help="plan this scene (a name under conf/scene or a .yaml path) with the run's weights "
        "instead of the run's own scene (network.arch=arms: any number of arms and boxes)",
    )
    p.add_argument(
        "--obstacles",
        type=vector,
        help="a layout for --start/--goal, or for every query of a query file without an "
        "'obstacles' array: K x 9 numbers (scenes with randomised obstacles)",
    )
    p.add_argument(
        "--allow-outside",
        action="store_true",
        help="plan in a layout outside the trained distribution (flagged; scenes with randomised obstacles)",
    )
    p.add_argument(
        "--phase",
        type=vector,
        help="the moving obstacles' phases for --start/--goal, one per layout row, rad (moving scenes)",
    )
    p.add_argument("--out", type=Path, help="write the JSON here instead of printing it")
    p.add_argument(
        "--trajectory", type=Path, help="also write timed trajectories (ROS 2 JointTrajectory JSON)"
    )
    p.add_argument(
        "--trajectory-csv", type=Path, help="also write timed trajectories as CSV (a query column)"
    )
    p.add_argument(
        "--per-arm",
        action="store_true",
        help="--trajectory: one JointTrajectory per arm instead of the virtual arm",
    )
    p.add_argument("--dt", type=float, default=0.01, help="trajectory sample period, s (default 0.01)")
    p.add_argument(
        "--method", choices=["spline", "segments"], default="spline", help="mammrl.trajectory.retime"
    )
    p.add_argument(
        "--fallback",
        default=None,
        help="the OMPL planner for queries no learned rollout solves (rrt_connect, bit_star, "
        f"prm_star; none: off; default {DEFAULT_FALLBACK})",
    )
    p.add_argument(
        "--fallback-time-limit",
        type=float,
        default=FALLBACK_TIME_LIMIT,
        help=f"the fallback's seconds per query (default {FALLBACK_TIME_LIMIT:g})",
    )
    p.add_argument("--no-shortcut", action="store_true", help="keep the learned rollouts' paths as they are")
    p.add_argument("--device", default="cpu")
    return p


@command
def main(argv: list[str] | None = None) -> int:
    import torch

    from mammrl.problem import QuerySet

    p = _parser()
    a = p.parse_args(argv)
    if (a.queries is None) == (a.start is None or a.goal is None):
        p.error("give either --start and --goal, or --queries")
    if not (math.isfinite(a.dt) and a.dt > 0):
        raise ValueError(f"--dt {a.dt} must be a positive number of seconds")
    if a.per_arm and not a.trajectory:
        raise ValueError(
            "--per-arm splits the --trajectory JSON by arm, and no --trajectory was given "
            "(--trajectory-csv always has the virtual arm's joints)"
        )
    _check_paths(a)  # before the run is read: nothing is planned for an output that cannot be written

    planner = _planner(a)
    timed = planner.scene.has_motion
    space = planner.scene.layouts
    # a family's run planning another scene: --allow-outside is about the family
    family = getattr(planner, "outside_family", None) is not None
    if space is None and (a.obstacles is not None or (a.allow_outside and not family)):
        option = "--obstacles" if a.obstacles is not None else "--allow-outside"
        raise ValueError(
            f"{option}: scene {planner.scene.name!r} has no randomised obstacles (it plans in its "
            "one fixed layout)"
        )
    layout = None  # --obstacles: one layout for every query, (K, 9)
    if a.obstacles is not None:
        if len(a.obstacles) != 9 * space.shape[0]:
            raise ValueError(
                f"--obstacles must be {9 * space.shape[0]} numbers (9 per randomised obstacle "
                f"{space.names}: centre xyz, size xyz, rpy), got {len(a.obstacles)}"
            )
        layout = torch.tensor(a.obstacles, dtype=torch.float64).reshape(space.shape)
        space.check(layout, a.allow_outside, name="--obstacles")
    obstacles = layout
    if a.queries is not None:
        members = _npz_members(a.queries)  # None: not an .npz, which QuerySet.load reports
        has_layouts = members is not None and "obstacles.npy" in members
        if space is not None and layout is None and members is not None and not has_layouts:
            raise ValueError(
                f"query file {a.queries} has no 'obstacles' array, and scene {planner.scene.name!r} "
                "plans each query in a layout: give one per query in the file, or one for all "
                "with --obstacles"
            )
        if layout is None:
            qs = QuerySet.load(a.queries, planner.scene, allow_outside=a.allow_outside)
            obstacles = qs.obstacles
        elif has_layouts:
            raise ValueError(
                f"--obstacles: the query file {a.queries} gives each query's layout already (its "
                "'obstacles' array); give one or the other"
            )
        else:  # the file's queries are checked in the --obstacles layout, as they are planned
            qs = QuerySet.load(a.queries, planner.scene.with_obstacles(layout.numpy()))
        start, goal, phase = qs.start, qs.goal, qs.phase
        if a.phase is not None:
            raise ValueError(f"--phase: the query file {a.queries} gives each query's phases already")
    else:
        start, goal = a.start, a.goal  # (dof,): an error names the length the user typed
        phase = None if a.phase is None else _phase(a.phase, planner.scene)
    extra = {"phase": phase} if timed else {}
    result = planner.plan(start, goal, obstacles=obstacles, allow_outside=a.allow_outside, **extra)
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
            "planner": result.planner[i],
            "path": None if result.paths[i] is None else result.paths[i].tolist(),
        }
        for i in range(len(result.success))
    ]
    if timed:  # each plan's instants, and where the obstacles were on their paths
        phases = space.phases(
            None if phase is None else torch.as_tensor(phase).reshape(-1, space.shape[0]).numpy(), len(rows)
        )
        for i, row in enumerate(rows):
            row["times"] = None if result.times[i] is None else result.times[i].tolist()
            row["phase"] = phases[i].tolist()
    if result.outside is not None:  # each query's layout, as planned
        layouts, _ = space.check(space.nominal if obstacles is None else obstacles, allow_outside=True)
        for i, row in enumerate(rows):
            row["obstacles"] = layouts[i if len(layouts) > 1 else 0].tolist()
            row["outside"] = bool(result.outside[i])
    head = {"run": str(a.run)} | ({"scene": planner.scene.name} if a.scene else {})
    if getattr(planner, "outside_family", None):  # planned with --allow-outside: what is out of range
        head["outside_family"] = planner.outside_family
    text = json.dumps({**head, "time_s": result.time_s, "queries": rows}, indent=1)
    scenes = [planner.scene] * len(rows)  # where each path is timed: its own layout's scene
    if result.outside is not None and not timed:
        from mammrl.planners.layouts import LayoutScenes

        fixed = LayoutScenes(planner.scene)
        scenes = [fixed[row["obstacles"]] for row in rows]
    timed_ok = True
    writes = []  # every file is written once everything is computed, each atomically
    if a.trajectory or a.trajectory_csv:
        timed_ok, writes = _trajectories(
            planner.scene, result.paths, a, scenes, result.times if timed else None
        )
    if a.out:
        writes.insert(0, (a.out, lambda tmp: tmp.write_text(text)))
    _write_all(writes)
    if not a.out:
        print(text)
    return 0 if result.success.all() and timed_ok else EXIT_FAILED


def _planner(a: argparse.Namespace):
    """The run's planner: the timed one among moving obstacles (which has no fallback), else
    the learned planner with ``--fallback`` (none, off: no fallback, as in a config)."""
    from mammrl.agents.checkpoint import outside_family, restore_actor
    from mammrl.planners import PolicyPlanner
    from mammrl.planners.moving import TimedPolicyPlanner
    from mammrl.problem.procedure import DEFAULT_FALLBACK, DEFAULT_SHORTCUT, fallback_name
    from mammrl.scene import load_scene_config

    other = None if a.scene is None else load_scene_config(a.scene)
    actor, scene, env_config, options = restore_actor(a.run, a.device, other, a.allow_outside)
    if scene.has_motion:
        if a.fallback is not None and fallback_name(a.fallback) is not None:
            raise ValueError(
                f"--fallback {a.fallback}: scene {scene.name!r} has moving obstacles, and a fallback "
                "plans a fixed workcell; give --fallback none"
            )
        if a.no_shortcut:
            raise ValueError(
                f"--no-shortcut: scene {scene.name!r} has moving obstacles, and its timed plans are the "
                "policy's own steps, never shortcut"
            )
        return TimedPolicyPlanner(actor, scene, env_config, **options)
    if a.phase is not None:
        raise ValueError(f"--phase: scene {scene.name!r} has no moving obstacle")
    fallback = fallback_name(DEFAULT_FALLBACK if a.fallback is None else a.fallback)
    planner = PolicyPlanner(
        actor,
        scene,
        env_config,
        **{
            **options,
            "fallback": fallback,
            "fallback_time_limit": a.fallback_time_limit,
            "shortcut": DEFAULT_SHORTCUT and not a.no_shortcut,
        },
    )
    if other is not None and a.allow_outside:  # a family's run planning a scene outside it: flagged
        planner.outside_family = outside_family(a.run, other)  # None: a run of one cell
    return planner


def _phase(values: list[float], scene) -> list[float]:
    """--phase, one number per layout row."""
    k = scene.layouts.shape[0]
    if len(values) != k:
        raise ValueError(
            f"--phase must be {k} numbers (one per layout row {scene.layouts.names}, rad), got {len(values)}"
        )
    return values


def _check_paths(a: argparse.Namespace) -> None:
    """Refuse, before any work, an output that cannot be written (a directory, a missing or
    read-only directory), two outputs on one file, an output over an input, and a --queries
    that is a directory (QuerySet.load would say it does not exist)."""
    if a.queries is not None and a.queries.is_dir():
        raise IsADirectoryError(
            f"--queries {a.queries} is a directory; expected a query file (.npz with arrays start and goal)"
        )
    outputs = {"--out": a.out, "--trajectory": a.trajectory, "--trajectory-csv": a.trajectory_csv}
    seen: dict[Path, str] = {}
    for option, path in outputs.items():
        if path is None:
            continue
        parent = path.parent
        if path.is_dir():
            raise IsADirectoryError(f"{option} {path} is a directory; expected a file to write")
        if not parent.exists():
            raise FileNotFoundError(f"{option} {path}: directory {parent} does not exist")
        if not parent.is_dir():
            raise NotADirectoryError(f"{option} {path}: {parent} is not a directory")
        if not os.access(parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
            raise PermissionError(f"{option} {path} cannot be written (permission denied)")
        key = path.resolve()
        if key in seen:
            raise ValueError(f"{seen[key]} and {option} name the same file {path}; give each its own")
        seen[key] = option
    for option, path in (("--queries", a.queries), ("the run", Path(a.run))):
        if path is not None and path.resolve() in seen:
            raise ValueError(f"{seen[path.resolve()]} {path} would overwrite {option}; write elsewhere")


def _npz_members(path: Path) -> list[str] | None:
    """The member names of an .npz (``obstacles.npy`` for an ``obstacles`` array), or None
    when it is not one: QuerySet.load then says what is wrong with the file."""
    try:
        with zipfile.ZipFile(path) as z:
            return z.namelist()
    except (OSError, zipfile.BadZipFile):
        return None


def _write_all(writes: list) -> None:
    """(path, write(tmp)) pairs: each written beside its path, then all renamed into place,
    so that a failure leaves no output half-written."""
    tmps = []
    try:
        for path, write in writes:
            tmp = path.with_name(f".{path.name}.tmp")
            tmps.append((tmp, path))
            write(tmp)
        for tmp, path in tmps:
            os.replace(tmp, path)
    finally:
        for tmp, _ in tmps:
            tmp.unlink(missing_ok=True)


def _trajectories(scene, paths, a: argparse.Namespace, scenes: list, times: list | None) -> tuple[bool, list]:
    """Time every found path (mammrl.trajectory) in its own query's scene (``scenes``: its
    layout's, on a scene with randomised obstacles), or keep it on its own clock where it has
    ``times`` (among moving obstacles); a path that cannot be timed gets ``null`` and its
    reason. (True when every path was timed, the (path, write) pairs of the files the flags
    asked for.)"""
    from mammrl.trajectory import (
        TrajectoryError,
        retime,
        timed_trajectory,
        trajectory_file,
        write_trajectories_csv,
    )

    trajs, reasons = [], []
    for p, own, when in zip(paths, scenes, times or [None] * len(paths), strict=True):
        try:
            if p is None:
                trajs.append(None)
            elif when is not None:
                trajs.append(timed_trajectory(own, p, when, dt=a.dt))
            else:
                trajs.append(retime(own, p, dt=a.dt, method=a.method))
            reasons.append("")  # trajectory_file says "no path" where there is none
        except TrajectoryError as e:
            trajs.append(None)
            reasons.append(str(e))
            print(f"warning: a path could not be timed: {e}", file=sys.stderr)
    writes = []
    if a.trajectory:
        method = a.method if times is None else "timed"  # on the plans' own clocks
        data = trajectory_file(scene, trajs, a.per_arm, reasons=reasons, dt=a.dt, method=method)
        text = json.dumps(data, indent=1)
        writes.append((a.trajectory, lambda tmp: tmp.write_text(text)))
    if a.trajectory_csv:
        writes.append((a.trajectory_csv, lambda tmp: write_trajectories_csv(tmp, scene, trajs)))
    return all(t is not None for t, p in zip(trajs, paths, strict=True) if p is not None), writes


if __name__ == "__main__":
    sys.exit(main())
