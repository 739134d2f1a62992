"""Segment checks in space-time: a move q0 -> q1 over [t0, t1] among moving obstacles.

A move is timed rest to rest (:func:`rest_to_rest`: the joints accelerate, then brake, along
the straight segment), so its configuration at each instant is known. The interval is cut
into pieces short enough that no moving box travels more than ``2 * MOVING_MARGIN`` over one.
Each piece is then the sub-segment its instants cover, checked certified (``Scene.segment_valid``)
against the obstacles at the piece's middle instant, each moving box grown by how far it
travels in half the piece. That grown box holds the box at every instant of the piece, and the
certified check covers every configuration of the sub-segment. So a valid move is free at
every instant of [t0, t1], whatever the timing inside a piece.

On a CPU scene the rule runs compiled (:func:`kernel_moving_segment`, which the learned
planner's compiled rollout calls per move): the moving rows in closed form
(:class:`MotionTables`), each piece's boxes set into the checker's tables and its sub-segment
certified by :func:`~mammrl.scene.compiled.kernel_segment`. The torch path is the same rule
for a scene on another device.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
import torch

from mammrl.scene.compiled import kernel_own_geometry, kernel_segment, kernel_workspace, set_layout
from mammrl.scene.layouts import MOVING_MARGIN
from mammrl.scene.motion import EpisodeMotion
from mammrl.scene.scene import Scene

__all__ = [
    "NOISE_SIGMAS",
    "MotionTables",
    "kernel_moving_segment",
    "kernel_rows_at",
    "kernel_velocities_at",
    "motion_tables",
    "min_move_time",
    "moving_segments_valid",
    "rest_to_rest",
    "rest_to_rest_rates",
    "scene_step_duration",
    "step_duration",
]

#: a step is timed for a move of alpha plus this many noise deviations on every joint
NOISE_SIGMAS = 6.0


def rest_to_rest(u: np.ndarray) -> np.ndarray:
    """The share of a move done at the share ``u`` of its time, starting and ending at rest with
    constant acceleration, then the same deceleration: 2 u^2, then 1 - 2 (1 - u)^2."""
    u = np.clip(u, 0.0, 1.0)
    return np.where(u <= 0.5, 2 * u * u, 1 - 2 * (1 - u) ** 2)


def rest_to_rest_rates(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first and second derivatives of :func:`rest_to_rest` in ``u``: 4 u and 4, then
    4 (1 - u) and -4."""
    u = np.clip(u, 0.0, 1.0)
    return np.where(u <= 0.5, 4 * u, 4 * (1 - u)), np.where(u <= 0.5, 4.0, -4.0)


def moving_segments_valid(
    scene: Scene,
    q0: Any,
    q1: Any,
    t0: Any,
    t1: Any,
    phase: Any = None,
    max_step: float = 0.01,
    layout: Any = None,
    episode: EpisodeMotion | None = None,
) -> np.ndarray:
    """bool (S,): each move ``q0 -> q1`` ((S, dof)), timed rest to rest over ``[t0, t1]`` ((S,)
    seconds, t1 > t0), is free at every instant among the scene's moving obstacles (phases
    ``phase`` (K,) or (S, K), None: each range's low end; the other rows ``layout``'s; or one
    episode's rows ``episode``, which a planner checking one move at a time builds once). The
    sub-segments are certified at ``max_step`` rad (module docstring)."""
    a = np.atleast_2d(np.asarray(q0, dtype=np.float64))
    b = np.atleast_2d(np.asarray(q1, dtype=np.float64))
    space = scene.layouts
    if not scene.has_motion:
        raise ValueError(f"scene {scene.name!r} has no moving obstacle: check its moves with segment_valid")
    n_seg = len(a)
    start = np.broadcast_to(np.asarray(t0, dtype=np.float64), (n_seg,))
    end = np.broadcast_to(np.asarray(t1, dtype=np.float64), (n_seg,))
    if a.shape != b.shape or a.shape[-1] != scene.dof:
        raise ValueError(f"q0 and q1 must both be (S, {scene.dof}), got {a.shape} and {b.shape}")
    if not (np.isfinite(start).all() and np.isfinite(end).all() and (end > start).all()):
        raise ValueError("each move needs finite times t0 < t1")
    if scene.use_compiled:
        if episode is not None:  # built once per episode: a search checks one move at a time
            if getattr(episode, "_tables", None) is None:
                episode._tables = motion_tables(scene, episode=episode).as_tuple()
            motion, which = episode._tables, np.zeros(n_seg, dtype=np.int64)
        else:
            ph = None if phase is None else _per_segment(phase, n_seg, space.shape[0])
            base = None if layout is None else _per_segment(layout, n_seg, space.shape)
            motion, which = motion_tables(scene, ph, base, n_seg).as_tuple(), np.arange(n_seg)
        out = np.empty(n_seg, dtype=bool)
        _moving_segments(
            a, b, start, end, which, float(max_step), motion, scene.compiled.kernel_tables(), out
        )
        return out
    speed = max(
        space.motions[row].max_speed(tuple(space.nominal[row, 0:3])) for row in space.moving
    )  # m/s: the fastest moving box's
    pieces = np.maximum(1, np.ceil(speed * (end - start) / (2 * MOVING_MARGIN))).astype(int)
    seg = np.repeat(np.arange(n_seg), pieces)
    first = np.cumsum(pieces) - pieces
    k = np.arange(len(seg)) - np.repeat(first, pieces)
    u0, u1 = k / pieces[seg], (k + 1) / pieces[seg]
    s0, s1 = rest_to_rest(u0)[:, None], rest_to_rest(u1)[:, None]
    lo, hi = a[seg] + s0 * (b[seg] - a[seg]), a[seg] + s1 * (b[seg] - a[seg])
    duration = (end - start)[seg]
    middle = start[seg] + (u0 + u1) / 2 * duration
    if episode is not None:
        rows = episode(middle)
    else:
        ph = None if phase is None else _per_segment(phase, n_seg, space.shape[0])[seg]
        base = None if layout is None else _per_segment(layout, n_seg, space.shape)[seg]
        rows = space.at(middle, ph, base).cpu().numpy()
    for row in space.moving:  # grown by the box's travel in half a piece, either way
        travel = space.motions[row].max_speed(tuple(space.nominal[row, 0:3])) * duration / pieces[seg] / 2
        rows[:, row, 3:6] += (2 * travel)[:, None]
    ok = scene.segment_valid(
        torch.as_tensor(lo), torch.as_tensor(hi), max_step, obstacles=torch.as_tensor(rows)
    )
    ok = ok.cpu().numpy()
    out = np.ones(n_seg, dtype=bool)
    np.logical_and.at(out, seg, ok)
    return out


def _per_segment(x: Any, n: int, shape: Any) -> np.ndarray:
    """``x`` with one entry per segment: one given for all is repeated."""
    arr = np.asarray(x, dtype=np.float64)
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    if arr.shape == shape:
        return np.broadcast_to(arr, (n, *shape))
    if arr.shape != (n, *shape):
        raise ValueError(f"expected {shape} or {(n, *shape)}, got {arr.shape}")
    return arr


def step_duration(alpha: float, velocity: float, acceleration: float) -> float:
    """Seconds for a rest-to-rest move of ``alpha`` rad on a joint with these limits (rad/s,
    rad/s^2): 2 sqrt(alpha / a) at the acceleration limit, unless its peak speed sqrt(alpha a)
    would pass the velocity limit, then 2 alpha / v (a triangle of that peak)."""
    return max(2 * math.sqrt(alpha / acceleration), 2 * alpha / velocity)


def min_move_time(scene: Scene, q0: Any, q1: Any) -> np.ndarray:
    """(S,) seconds: the shortest rest-to-rest time of each move ``q0 -> q1`` ((S, dof)) within
    every joint's velocity and acceleration limits, the slowest joint's :func:`step_duration`."""
    d = np.abs(
        np.atleast_2d(np.asarray(q1, dtype=np.float64)) - np.atleast_2d(np.asarray(q0, dtype=np.float64))
    )
    v = scene.velocity_limits.cpu().double().numpy()
    a = scene.acceleration_limits.cpu().double().numpy()
    return np.maximum(2 * np.sqrt(d / a), 2 * d / v).max(axis=-1)


def scene_step_duration(scene: Scene, alpha: float, noise_std: float = 0.0) -> float:
    """Seconds per MDP step on ``scene``: a step moves each joint by at most ``alpha`` (the action
    is in the unit ball) plus its noise, taken here as ``NOISE_SIGMAS`` deviations; the slowest
    joint's rest-to-rest time for that move (:func:`step_duration`) is every step's."""
    reach = alpha + NOISE_SIGMAS * noise_std
    limits = zip(scene.velocity_limits.tolist(), scene.acceleration_limits.tolist(), strict=True)
    return max(step_duration(reach, v, a) for v, a in limits)


@dataclass(frozen=True)
class MotionTables:
    """A batch of episodes' obstacles for compiled callers, in closed form: episode i's row r at
    time t is ``base[i, r]``, a moving row m (layout row ``rows[m]``) displaced by
    ``a cos u + b sin u + c`` with ``u = omega t + phase[i, m]`` (the scene's
    ``LayoutSpace.path_terms``, as :class:`~mammrl.scene.motion.EpisodeMotion`'s); ``speed`` (M,)
    each moving row's speed bound, ``boxes`` the checker's box indices of the layout rows."""

    boxes: np.ndarray  # (K,) int64
    base: np.ndarray  # (B, K, 9) float64, each moving row at its file centre
    rows: np.ndarray  # (M,) int64
    a: np.ndarray  # (M, 3)
    b: np.ndarray  # (M, 3)
    c: np.ndarray  # (M, 3)
    omega: np.ndarray  # (M,) rad/s
    phase: np.ndarray  # (B, M) rad
    speed: np.ndarray  # (M,) m/s

    def as_tuple(self) -> tuple:
        return (
            self.boxes, self.base, self.rows, self.a, self.b, self.c, self.omega, self.phase,
            self.speed, float(MOVING_MARGIN),
        )  # fmt: skip

    def at(self, t: float) -> np.ndarray:
        """(B, K, 9) every episode's rows at time ``t`` (s)."""
        out = self.base.copy()
        u = (self.omega * t + self.phase)[..., None]  # (B, M, 1)
        out[:, self.rows, 0:3] += self.a * np.cos(u) + self.b * np.sin(u) + self.c
        return out


def motion_tables(
    scene: Scene, phase: Any = None, layout: Any = None, n: int = 1, episode: EpisodeMotion | None = None
) -> MotionTables:
    """The :class:`MotionTables` of ``n`` episodes with phases ``phase`` ((K,) or (n, K); None:
    each range's low end) and other rows ``layout``'s ((K, 9) or (n, K, 9); None: nominal), or of
    one ``episode``."""
    space = scene.layouts
    rows = np.array(space.moving, dtype=np.int64)
    a, b, c = space.path_terms
    boxes = scene.compiled.layout_boxes
    if episode is not None:
        return MotionTables(
            boxes, episode.base[None].copy(), rows, episode.a, episode.b, episode.c,
            np.asarray(episode.omega, dtype=np.float64), episode.phase[None].copy(), space.path_speeds,
        )  # fmt: skip
    ph = space.phases(phase, n)
    lay = space.nominal if layout is None else np.asarray(layout, dtype=np.float64)
    base = np.array(np.broadcast_to(lay, (n, *space.shape)))
    base[:, rows, 0:3] = space.nominal[rows, 0:3]  # a moving row's path is about its file centre
    return MotionTables(
        boxes, base, rows, a, b, c, space.path_rates, np.ascontiguousarray(ph[:, rows]), space.path_speeds
    )


@numba.njit(cache=True, fastmath=False)
def kernel_rows_at(motion, i, t, out):
    """``out`` (K, 9): episode i's layout rows at time t (s)."""
    _, base, rows, a, b, c, omega, phase, _, _ = motion
    e = i if base.shape[0] > 1 else 0
    for k in range(base.shape[1]):
        for j in range(9):
            out[k, j] = base[e, k, j]
    for m in range(rows.shape[0]):
        u = omega[m] * t + phase[e, m]
        cu, su = math.cos(u), math.sin(u)
        for j in range(3):
            out[rows[m], j] += a[m, j] * cu + b[m, j] * su + c[m, j]


@numba.njit(cache=True, fastmath=False)
def kernel_velocities_at(motion, i, t, out):
    """``out`` (K, 3): episode i's rows' centre velocities at time t (m/s; 0 for a fixed row)."""
    _, base, rows, a, b, _, omega, phase, _, _ = motion
    e = i if base.shape[0] > 1 else 0
    out[:] = 0.0
    for m in range(rows.shape[0]):
        u = omega[m] * t + phase[e, m]
        cu, su = math.cos(u), math.sin(u)
        for j in range(3):
            out[rows[m], j] = omega[m] * (b[m, j] * cu - a[m, j] * su)


@numba.njit(cache=True, fastmath=False)
def _rest_to_rest(u):
    return 2 * u * u if u <= 0.5 else 1 - 2 * (1 - u) ** 2


@numba.njit(cache=True, fastmath=False)
def kernel_moving_segment(q0, q1, t0, t1, step, motion, i, tables, geo, half, work, scratch):
    """:func:`moving_segments_valid` of one move q0 -> q1 (float64) over [t0, t1] in episode i of
    ``motion`` (:meth:`MotionTables.as_tuple`), for compiled callers: ``geo`` and ``half`` copies
    of the checker's tables that this overwrites with each piece's boxes, ``work`` from
    :func:`~mammrl.scene.compiled.kernel_workspace`; ``scratch`` = (rows (1, K, 9), lo, hi (dof,))."""
    boxes, _, rows, _, _, _, _, _, speed, margin = motion
    lay, lo, hi = scratch
    top = 0.0
    for m in range(speed.shape[0]):
        top = max(top, speed[m])
    duration = t1 - t0
    pieces = max(1, int(math.ceil(top * duration / (2 * margin))))
    for k in range(pieces):
        u0, u1 = k / pieces, (k + 1) / pieces
        s0, s1 = _rest_to_rest(u0), _rest_to_rest(u1)
        for j in range(q0.shape[0]):
            lo[j] = q0[j] + s0 * (q1[j] - q0[j])
            hi[j] = q0[j] + s1 * (q1[j] - q0[j])
        kernel_rows_at(motion, i, t0 + (u0 + u1) / 2 * duration, lay[0])
        for m in range(rows.shape[0]):  # grown by the box's travel in half a piece, either way
            travel = speed[m] * duration / pieces / 2
            for j in range(3):
                lay[0, rows[m], 3 + j] += 2 * travel
        set_layout(0, geo, half, (boxes, lay))
        if not kernel_segment(lo, hi, step, True, tables, geo, half, work):
            return False
    return True


@numba.njit(cache=True)
def _moving_segments(q0, q1, t0, t1, which, step, motion, tables, out):
    """:func:`kernel_moving_segment` per segment s, in episode ``which[s]``."""
    geo, half = kernel_own_geometry(tables[0], tables[1])
    work = kernel_workspace(geo, q0.shape[1])
    scratch = (np.empty((1, motion[1].shape[1], 9)), np.empty(q0.shape[1]), np.empty(q0.shape[1]))
    for s in range(q0.shape[0]):
        out[s] = kernel_moving_segment(
            q0[s], q1[s], t0[s], t1[s], step, motion, which[s], tables, geo, half, work, scratch
        )
