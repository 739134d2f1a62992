"""Timed trajectories from planned paths, within the joints' velocity and acceleration limits.

A path is a list of waypoints joined by straight, validated segments; a robot needs
positions, velocities and accelerations against time. :func:`retime` gives them with
TOPP-RA (``toppra``: time-optimal parameterization along a fixed geometric path), and keeps
the executed motion as safe as the path:

- ``method="spline"`` (default): a cubic spline through the waypoints (chord-length
  parameter, at rest at both ends), timed by TOPP-RA. A spline cuts the path's corners, so
  every sample and the straight motion between consecutive samples are checked at
  ``validate_step``; where the check fails, the segments near the failing samples get
  their midpoints as extra waypoints (the spline then hugs them) and the path is timed
  again, ``max_repairs`` times at most, then it falls back to ``"segments"``.
- ``method="segments"``: the segments exactly, at rest at every waypoint, each one the
  time-optimal rest-to-rest straight move (trapezoidal in the path parameter) under the
  per-joint limits, sampled at every waypoint as well as every ``dt``: the straight motion
  between samples stays on the segments whatever ``dt``. Slower to execute, never off the
  validated path.

Limits hold at every sample (the trajectory is slowed uniformly where TOPP-RA's piecewise
constant acceleration overshoots between its grid points) and the trajectory starts and
ends at rest, exactly at the path's start and goal (a path without motion, start = goal, is
one sample at rest). :class:`Trajectory` writes ROS 2
``trajectory_msgs/JointTrajectory`` data (:meth:`Trajectory.to_ros`) and CSV.
"""

from __future__ import annotations

import csv
import logging
import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from mammrl.errors import UserError
from mammrl.scene import Scene

__all__ = [
    "METHODS",
    "Trajectory",
    "TrajectoryError",
    "check_trajectory",
    "load_trajectory",
    "retime",
    "ros_joint_names",
    "timed_trajectory",
    "trajectory_file",
    "write_trajectories_csv",
]

METHODS = ("spline", "segments")
_SAME = 1e-9  # rad: consecutive waypoints closer than this are one waypoint
_SAME_TIME = 1e-9  # s: a grid sample this close to a waypoint's instant gives way to it


class TrajectoryError(UserError):
    """A path that cannot be timed (the message says why)."""


@dataclass(frozen=True)
class Trajectory:
    """Samples every ``dt`` s (the last one at ``duration``; ``"segments"`` also at every
    waypoint), float64: ``times`` (T,), ``positions``, ``velocities``, ``accelerations``
    (T, dof) in the scene's joint order. A path without motion (start = goal) is one sample
    at rest, duration 0."""

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    method: str  # the method that produced it ("segments" also when a spline fell back)
    repairs: int = 0  # rounds of extra waypoints the spline needed

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def to_ros(self, scene: Scene, per_arm: bool = False) -> dict:
        """``trajectory_msgs/JointTrajectory`` as a dict (JSON-ready): ``joint_names`` and
        ``points`` with ``positions``, ``velocities``, ``accelerations`` and
        ``time_from_start`` {``sec``, ``nanosec``}. One trajectory for the virtual arm
        (joints named ``<arm>_<joint>``, :func:`ros_joint_names`), or with ``per_arm`` one per
        arm, keyed by the arm's name, its joints named as on the robot itself (the arm type's
        joint names, ``shoulder_pan_joint`` ...; else ``joint1`` ... as on an OpenMANIPULATOR-X)."""
        if not per_arm:
            return _joint_trajectory(ros_joint_names(scene), self, slice(None))
        names = _arm_joint_names(scene)
        return {
            arm: _joint_trajectory(names[arm], self, cols) for arm, cols in scene.spec.arm_slices().items()
        }

    def write_csv(
        self, path: str | Path, scene: Scene, query: int | None = None, append: bool = False
    ) -> Path:
        """One row per sample: ``time``, then ``<joint>_pos``, ``_vel``, ``_acc`` per joint
        (``query`` first when given, to hold several trajectories in one file)."""
        path, header = Path(path), _csv_header(scene, query is not None)
        rows = np.column_stack([self.times, self.positions, self.velocities, self.accelerations])
        with open(path, "a" if append else "w", newline="") as f:
            w = csv.writer(f)
            if not append or path.stat().st_size == 0:
                w.writerow(header)
            for row in rows:
                w.writerow(([query] if query is not None else []) + [repr(float(x)) for x in row])
        return path

    @classmethod
    def from_ros(cls, msg: dict, method: str = "spline") -> Trajectory:
        """The virtual arm's trajectory back from :meth:`to_ros` (``per_arm=False``) data."""
        points = msg["points"]
        times = np.array(
            [p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in points]
        )
        arrays = [
            np.array([p[k] for p in points], dtype=np.float64)
            for k in ("positions", "velocities", "accelerations")
        ]
        return cls(times, *arrays, method=method)


def _csv_header(scene: Scene, query: bool) -> list[str]:
    names = ros_joint_names(scene)
    return (
        (["query"] if query else []) + ["time"] + [f"{n}_{k}" for k in ("pos", "vel", "acc") for n in names]
    )


def write_trajectories_csv(path: str | Path, scene: Scene, trajs: list[Trajectory | None]) -> Path:
    """Every trajectory of ``trajs`` in one CSV, its index in the ``query`` column (``None``:
    no rows). The header is always written, so a file where nothing was timed is still a valid
    (empty) table; the file is written beside ``path`` and renamed, never left half-written."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "w", newline="") as f:
            csv.writer(f).writerow(_csv_header(scene, True))
        for i, t in enumerate(trajs):
            if t is not None:
                t.write_csv(tmp, scene, query=i, append=True)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _arm_joint_names(scene: Scene) -> dict[str, list[str]]:
    """Per arm, its joints' names on the robot: the arm type's (``shoulder_pan_joint``), else
    ``joint<k>`` (k counts from 1 on each arm)."""
    joints = scene.spec.joint_specs()
    return {
        arm: [j.name or f"joint{k + 1}" for k, j in enumerate(joints[cols])]
        for arm, cols in scene.spec.arm_slices().items()
    }


def ros_joint_names(scene: Scene) -> list[str]:
    """``<arm>_<joint>`` for every joint, in the order of q (``arm1_shoulder_pan_joint``,
    ``arm1_joint1``): each arm's joint names prefixed with the arm's name."""
    return [f"{arm}_{name}" for arm, names in _arm_joint_names(scene).items() for name in names]


def _joint_trajectory(names: list[str], traj: Trajectory, cols: slice) -> dict:
    points = []
    for i, t in enumerate(traj.times):
        ns = round(float(t) * 1e9)
        points.append(
            {
                "positions": traj.positions[i, cols].tolist(),
                "velocities": traj.velocities[i, cols].tolist(),
                "accelerations": traj.accelerations[i, cols].tolist(),
                "time_from_start": {"sec": ns // 10**9, "nanosec": ns % 10**9},
            }
        )
    return {"joint_names": list(names), "points": points}


# --------------------------------------------------------------------------- retiming


def retime(
    scene: Scene,
    path: np.ndarray | torch.Tensor | list,
    dt: float = 0.01,
    method: str = "spline",
    validate_step: float = 0.01,
    max_repairs: int = 4,
) -> Trajectory:
    """Time ``path`` (L, dof), L ≥ 2, within ``scene.velocity_limits`` and
    ``scene.acceleration_limits``; see the module docstring for the two methods. Any ``dt``
    works: ``"segments"`` also samples every waypoint, so the straight motion between samples
    stays on the path's segments however far apart they are (a spline sampled too sparsely to
    pass the check between samples falls back to it). A path without motion (all waypoints
    one configuration: start = goal) is the trivial trajectory, one sample at rest. Raises
    :class:`TrajectoryError` (a ``ValueError``) on a bad path or one that cannot be timed."""
    if method not in METHODS:
        raise ValueError(f"method {method!r} is unknown; expected one of {list(METHODS)}")
    dt = _positive("dt", dt, "seconds")
    validate_step = _positive("validate_step", validate_step, "radians")
    if (
        isinstance(max_repairs, bool | np.bool_)
        or not isinstance(max_repairs, numbers.Integral)
        or max_repairs < 0
    ):
        raise ValueError(f"max_repairs={max_repairs!r} must be an integer >= 0")
    way = _dedupe(_check_path(scene, path))
    vmax, amax = _limits(scene)
    if len(way) == 1:  # start = goal: nothing to time, but the robot must be somewhere valid
        q = torch.as_tensor(way, dtype=scene.dtype, device=scene.device)
        if not bool(scene.is_valid(q).all()):
            raise TrajectoryError(
                f"the path's one configuration {np.round(way[0], 4).tolist()} is in collision"
            )
        zero = np.zeros_like(way)
        return Trajectory(np.zeros(1), way.copy(), zero, zero.copy(), method, 0)
    if method == "spline":
        points = way
        for repairs in range(max_repairs + 1):
            traj = _spline(points, vmax, amax, dt, repairs)
            if traj is None:  # TOPP-RA found no parameterization: stop at every waypoint
                break
            bad = _unsafe_samples(scene, traj.positions, validate_step)
            if not bad.size:
                return traj
            points = _refine(points, traj.positions[bad])
    traj = _segments(way, vmax, amax, dt)
    bad = _unsafe_samples(scene, traj.positions, validate_step)
    if bad.size:  # the motion is on the path's segments (the chords between samples aside)
        q = traj.positions[bad[0]]
        raise TrajectoryError(
            f"the path is not collision-free at validate_step={validate_step}: the motion near "
            f"{np.round(q, 4).tolist()} (t = {traj.times[bad[0]]:.3f} s) is in collision"
        )
    return traj


def timed_trajectory(scene: Scene, path: np.ndarray, times: np.ndarray, dt: float = 0.01) -> Trajectory:
    """A plan that is timed already (among moving obstacles: ``TimedPlanResult``'s ``paths[i]``
    at ``times[i]``), kept on its own clock: each move rest to rest over its interval
    (:func:`~mammrl.scene.spacetime.rest_to_rest`), as the space-time check certified it, sampled
    every ``dt`` s and at every waypoint. Raises :class:`TrajectoryError` where the times do
    not increase or a move is faster than the joints' limits allow."""
    from mammrl.scene.spacetime import rest_to_rest, rest_to_rest_rates

    dt = _positive("dt", dt, "seconds")
    way = _check_path(scene, path)
    when = np.asarray(times, dtype=np.float64).reshape(-1)
    if when.shape != (len(way),) or not np.isfinite(when).all() or not (np.diff(when) > 0).all():
        raise TrajectoryError(
            f"times must be {len(way)} increasing finite seconds, one per waypoint, got {when[:8]}"
        )
    vmax, amax = _limits(scene)
    d, span = np.diff(way, axis=0), np.diff(when)
    over = np.maximum(2 * np.abs(d) / span[:, None] / vmax, 4 * np.abs(d) / span[:, None] ** 2 / amax).max(1)
    if (over > 1 + 1e-9).any():
        k = int(np.argmax(over))
        raise TrajectoryError(
            f"move {k} ({span[k]:.4g} s) is {over[k]:.4f}x faster than the joint limits allow"
        )
    t = np.union1d(np.append(np.arange(when[0], when[-1], dt), when[-1]), when)
    k = np.clip(np.searchsorted(when, t, side="right") - 1, 0, len(d) - 1)
    u = (t - when[k]) / span[k]
    rate, accel = rest_to_rest_rates(u)
    q = way[k] + rest_to_rest(u)[:, None] * d[k]
    qd = rate[:, None] * d[k] / span[k, None]
    qdd = accel[:, None] * d[k] / span[k, None] ** 2
    qd[np.isin(t, when)] = 0.0  # at rest at every waypoint
    q[np.isin(t, when)] = way[np.searchsorted(when, t[np.isin(t, when)])]
    return Trajectory(t - when[0], q, qd, qdd, "timed", 0)


def _positive(name: str, value: object, unit: str) -> float:
    """``value`` as a float if it is a finite real number > 0 (numpy scalars included; a bool
    is not a number here: ``dt=True`` would silently be 1 s); else a ValueError naming it."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ValueError(
            f"{name}={value!r} must be a positive number of {unit}, got a {type(value).__name__}"
        )
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name}={value!r} must be a positive number of {unit}")
    return float(value)


def _limits(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The scene's velocity and acceleration limits, float64 arrays (dof,)."""
    return tuple(x.double().cpu().numpy() for x in (scene.velocity_limits, scene.acceleration_limits))


def _check_path(scene: Scene, path: np.ndarray | torch.Tensor | list) -> np.ndarray:
    if isinstance(path, torch.Tensor):
        path = path.detach().cpu().numpy()
    try:
        way = np.asarray(path, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise TrajectoryError(f"path must be an array of numbers (L, {scene.dof}): {e}") from None
    if way.ndim != 2 or way.shape[1] != scene.dof:
        raise TrajectoryError(
            f"path must have shape (L, {scene.dof}) for scene {scene.name!r}, got {way.shape}"
        )
    if len(way) < 2:
        raise TrajectoryError(f"path must have at least 2 waypoints (start and goal), got {len(way)}")
    if not np.isfinite(way).all():
        i = int(np.nonzero(~np.isfinite(way).all(1))[0][0])
        raise TrajectoryError(f"path waypoint {i} is not finite: {way[i].tolist()}")
    low, high = (x.double().cpu().numpy() for x in (scene.joint_low, scene.joint_high))
    qt = torch.as_tensor(way, dtype=scene.dtype, device=scene.device)
    outside = ((qt <= scene.joint_low) | (qt >= scene.joint_high)).cpu().numpy()  # as within_limits
    if outside.any():
        i, j = (int(x[0]) for x in np.nonzero(outside))
        raise TrajectoryError(
            f"path waypoint {i} is outside the joint limits: {scene.joint_names[j]} = {way[i, j]:.6g} "
            f"not in ({low[j]:.6g}, {high[j]:.6g})"
        )
    return way


def _dedupe(way: np.ndarray) -> np.ndarray:
    out = [way[0]]
    for q in way[1:]:
        if np.linalg.norm(q - out[-1]) > _SAME:
            out.append(q)
    if len(out) > 1:
        out[-1] = way[-1]  # the goal stays exact
    return np.array(out)


def _spline(
    way: np.ndarray, vmax: np.ndarray, amax: np.ndarray, dt: float, repairs: int
) -> Trajectory | None:
    import toppra
    from toppra import algorithm, constraint

    logging.getLogger("toppra").setLevel(logging.WARNING)  # its grid and solver messages
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(way, axis=0), axis=1))])
    geometric = toppra.SplineInterpolator(s, way, bc_type="clamped")
    limits = [
        constraint.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1)),
        constraint.JointAccelerationConstraint(np.stack([-amax, amax], axis=1)),
    ]
    timed = algorithm.TOPPRA(limits, geometric, parametrizer="ParametrizeConstAccel").compute_trajectory(0, 0)
    if timed is None:
        return None
    duration = float(timed.duration)

    def sample(t):
        return timed(t), timed(t, 1), timed(t, 2)

    return _finish(way, sample, duration, vmax, amax, dt, "spline", repairs)


def _segments(way: np.ndarray, vmax: np.ndarray, amax: np.ndarray, dt: float) -> Trajectory:
    """Rest-to-rest straight moves: on segment d = q1 - q0, q = q0 + u d with u in [0, 1];
    the joints' limits bound u' by min(v/|d|) and u'' by min(a/|d|): a trapezoid (or a
    triangle) in u, the time-optimal rest-to-rest profile."""
    d = np.diff(way, axis=0)
    with np.errstate(divide="ignore"):
        vu = np.min(vmax / np.abs(d), axis=1)
        au = np.min(amax / np.abs(d), axis=1)
    t_acc = np.minimum(vu / au, np.sqrt(1.0 / au))  # time to reach the cruise (or peak) speed
    peak = au * t_acc
    t_cruise = np.maximum(0.0, 1.0 / np.maximum(peak, 1e-300) - t_acc)
    seg_t = 2 * t_acc + t_cruise
    start_t = np.concatenate([[0.0], np.cumsum(seg_t)])

    def sample(t):
        t = np.asarray(t, dtype=np.float64)
        k = np.clip(np.searchsorted(start_t, t, side="right") - 1, 0, len(d) - 1)
        tau = np.clip(t - start_t[k], 0.0, seg_t[k])
        ta, tc, a, v = t_acc[k], t_cruise[k], au[k], peak[k]
        dec = np.maximum(0.0, tau - ta - tc)
        u = 0.5 * a * np.minimum(tau, ta) ** 2 + v * np.clip(tau - ta, 0.0, tc) + v * dec - 0.5 * a * dec**2
        ud = np.where(tau < ta, a * tau, np.where(tau < ta + tc, v, v - a * dec))
        udd = np.where(tau < ta, a, np.where(tau < ta + tc, 0.0, -a))
        return way[k] + u[:, None] * d[k], ud[:, None] * d[k], udd[:, None] * d[k]

    # every waypoint's instant is a sample too: the chord between two samples then never
    # leaves a segment, whatever dt (at dt = 100 s the samples are the waypoints)
    return _finish(way, sample, float(start_t[-1]), vmax, amax, dt, "segments", 0, keep=start_t)


def _finish(way, sample, duration, vmax, amax, dt, method, repairs, keep=None) -> Trajectory:
    """Sample every dt (and at the end, and at the path times ``keep``), slowed uniformly
    until every sample is within the limits, and so are the velocities and accelerations the
    positions imply between samples (divided differences): time x c divides velocities by c
    and accelerations by c² (the samples move with c, so the factor is checked again on
    them)."""
    c = 1.0
    for attempt in range(8):
        times, at = _sample_times(duration, dt, c, keep)
        q, qd, qdd = (np.asarray(x, dtype=np.float64) for x in sample(at))
        qd, qdd = qd / c, qdd / c**2
        slope, second = _divided_differences(q, times)  # what the positions imply in between
        over = max(
            float(np.max(np.abs(qd) / vmax)),
            math.sqrt(float(np.max(np.abs(qdd) / amax))),
            float(np.max(np.abs(slope) / vmax, initial=0.0)),
            math.sqrt(float(np.max(np.abs(second) / amax, initial=0.0))),
        )
        if over <= 1.0 + 1e-9:
            break
        # the samples move with c, so the factor is met only nearly: a growing margin ends it
        c *= over * (1.0 + 1e-6 * 4**attempt)
    else:
        raise TrajectoryError(f"the timed path stays {over:.4f}x beyond the joint limits after slowing down")
    ends = float(np.abs(qd[[0, -1]]).max())
    if ends > 1e-6 or np.abs(q[[0, -1]] - way[[0, -1]]).max() > 1e-6:
        raise TrajectoryError(f"the timed path does not start and end at rest at its ends (speed {ends:.3g})")
    q[0], q[-1] = way[0], way[-1]  # exact, from float noise of ~1e-12
    qd[0], qd[-1] = 0.0, 0.0
    return Trajectory(times, q, qd, qdd, method, repairs)


def _divided_differences(q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first divided differences, twice the second ones) of positions q (T, dof) at times t:
    a velocity and a (weighted mean) acceleration the motion had between the samples."""
    h = np.diff(t)[:, None]
    slope = np.diff(q, axis=0) / h
    return slope, 2 * np.diff(slope, axis=0) / (h[1:] + h[:-1])


def _sample_times(
    duration: float, dt: float, c: float, keep: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """(sample times, the path times they sample) of a trajectory slowed by ``c``: every dt
    and the end, and the path times ``keep`` exactly (a grid time within _SAME_TIME of one
    gives way to it)."""
    times = _grid(duration * c, dt)
    if keep is None:
        return times, times / c
    kept = np.asarray(keep, dtype=np.float64) * c
    near = np.abs(times[:, None] - kept[None, :]).min(axis=1) <= _SAME_TIME
    grid = times[~near]
    order = np.argsort(np.concatenate([grid, kept]), kind="stable")
    return np.concatenate([grid, kept])[order], np.concatenate([grid / c, keep])[order]


def _grid(duration: float, dt: float) -> np.ndarray:
    n = int(math.floor(duration / dt + 1e-9))
    times = np.arange(n + 1, dtype=np.float64) * dt
    return times if times[-1] >= duration - 1e-12 else np.append(times, duration)


def _unsafe_samples(scene: Scene, q: np.ndarray, step: float) -> np.ndarray:
    """Indices of the samples that are in collision or start a motion to the next sample
    that is. The motions are certified (``scene.segment_valid``) at a tenth of ``step``: the
    chords between samples run beside the path, often within millimetres of what it grazes,
    where a certificate at ``step`` itself would refuse some that are free."""
    qt = torch.as_tensor(q, dtype=scene.dtype, device=scene.device)
    ok = scene.is_valid(qt).cpu().numpy()
    if len(q) > 1:  # a trivial trajectory (one sample) has no motion to check
        ok[:-1] &= scene.segment_valid(qt[:-1], qt[1:], step / 10).cpu().numpy()
    return np.nonzero(~ok)[0]


def _refine(way: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """The waypoints with the midpoints of the segments nearest to the failing samples
    added (the path's geometry is unchanged; the spline through them stays closer to it)."""
    a, d = way[:-1], np.diff(way, axis=0)  # segments a + u d, u in [0, 1]
    u = np.clip(np.einsum("psj,sj->ps", bad[:, None, :] - a[None], d) / np.einsum("sj,sj->s", d, d), 0, 1)
    dist = np.linalg.norm(bad[:, None, :] - (a[None] + u[..., None] * d[None]), axis=-1)
    nearest = dist.argmin(axis=1)  # and its neighbours on both sides
    near = set(np.clip(np.concatenate([nearest - 1, nearest, nearest + 1]), 0, len(d) - 1).tolist())
    out = []
    for i in range(len(d)):
        out.append(way[i])
        if i in near:
            out.append(way[i] + 0.5 * d[i])
    out.append(way[-1])
    return np.array(out)


def check_trajectory(scene: Scene, traj: Trajectory, validate_step: float = 0.01, tol: float = 0.01) -> dict:
    """Violations of a trajectory, counted per sample: a velocity or acceleration beyond its
    limit by more than ``tol`` (relative), either as reported or as the positions imply (a
    first divided difference is a velocity the motion had in between, twice a second one an
    acceleration: they bound the motion without trusting the reported values), samples or
    motions between samples in collision, and ends not at rest. ``mammrl.bench trajectory``
    prints these."""
    validate_step = _positive("validate_step", validate_step, "radians")
    vmax, amax = (x * (1 + tol) for x in _limits(scene))
    slope, second = _divided_differences(traj.positions, traj.times)
    return {
        "velocity": int((np.abs(traj.velocities) > vmax).any(1).sum() + (np.abs(slope) > vmax).any(1).sum()),
        "acceleration": int(
            (np.abs(traj.accelerations) > amax).any(1).sum() + (np.abs(second) > amax).any(1).sum()
        ),
        "collision": int(len(_unsafe_samples(scene, traj.positions, validate_step))),
        "not_at_rest": int(bool(np.abs(traj.velocities[[0, -1]]).max() > 0)),
    }


# --------------------------------------------------------------------------- files

FILE_FORMAT = "mammrl-trajectories"


def trajectory_file(
    scene: Scene,
    trajs: list[Trajectory | None],
    per_arm: bool = False,
    reasons: list[str] | None = None,
    **info,
) -> dict:
    """The JSON written by ``mammrl.plan --trajectory``: the scene (name and geometry
    fingerprint), the layout, ``info`` and per query the method that timed it, its repairs
    and either ``joint_trajectory`` (the virtual arm) or ``joint_trajectories`` (one per
    arm, by name); ``null`` with a ``reason`` for a query without one."""
    key = "joint_trajectories" if per_arm else "joint_trajectory"
    rows = []
    for i, t in enumerate(trajs):
        row = {"query": i, "duration_s": None, "method": None, "repairs": None, key: None}
        if t is not None:
            row.update(
                duration_s=t.duration, method=t.method, repairs=t.repairs, **{key: t.to_ros(scene, per_arm)}
            )
        else:
            row["reason"] = (reasons[i] if reasons else "") or "no path"
        rows.append(row)
    layout = "per_arm" if per_arm else "virtual_arm"
    return {
        "format": FILE_FORMAT,
        "scene": scene.name,
        "scene_fingerprint": scene.spec.fingerprint(),
        "layout": layout,
        **info,
        "trajectories": rows,
    }


def load_trajectory(path: str | Path, index: int = 0) -> tuple[Scene, Trajectory]:
    """(scene, trajectory of query ``index``) from a :func:`trajectory_file` JSON, in the
    scene's joint order whatever its layout. The scene is loaded by its name and must have
    the geometry the file was written for (its fingerprint) and the trajectory's joints."""
    from mammrl.scene import load_scene
    from mammrl.validation import read_json

    data = read_json(path, "trajectory file")
    if not isinstance(data, dict) or data.get("format") != FILE_FORMAT:
        raise ValueError(
            f"trajectory file {path} was not written by mammrl.plan --trajectory (no format {FILE_FORMAT!r})"
        )
    try:
        rows, name, layout = data["trajectories"], data["scene"], data["layout"]
        if not 0 <= index < len(rows):
            raise IndexError(index)
        row = rows[index]
        msg = row.get("joint_trajectory") or row.get("joint_trajectories")
        if msg is None:
            why = row.get("reason") or "planning failed"
            raise ValueError(f"trajectory file {path}: query {index} has no trajectory ({why})")
        # per arm: the arms side by side, in the file's (the scene's) order
        parts = [Trajectory.from_ros(m) for m in (msg.values() if layout == "per_arm" else [msg])]
        stacked = [
            np.concatenate([getattr(p, k) for p in parts], axis=1)
            for k in ("positions", "velocities", "accelerations")
        ]
        method, repairs = row.get("method") or "spline", row.get("repairs") or 0
        traj = Trajectory(parts[0].times, *stacked, method=method, repairs=repairs)
    except IndexError:
        raise ValueError(
            f"--index {index} is out of range: {path} holds {len(rows)} trajectory(ies)"
        ) from None
    except (KeyError, TypeError, AttributeError) as e:
        raise ValueError(f"trajectory file {path} is malformed ({type(e).__name__}: {e})") from None
    scene = load_scene(name)
    if data.get("scene_fingerprint") not in (None, scene.spec.fingerprint()):
        raise ValueError(
            f"trajectory file {path} was written for another geometry of scene {name!r} "
            f"(fingerprint {data['scene_fingerprint']}, conf has {scene.spec.fingerprint()})"
        )
    if traj.positions.ndim != 2 or traj.positions.shape[1] != scene.dof:
        raise ValueError(
            f"trajectory file {path}: query {index} has {traj.positions.shape[-1]} joints, {name} {scene.dof}"
        )
    return scene, traj
