"""Segment checks in space-time: a move q0 -> q1 over [t0, t1] among moving obstacles.

A move is timed rest to rest (:func:`rest_to_rest`: the joints accelerate, then brake, along
the straight segment), so its configuration at each instant is known. The interval is cut
into pieces short enough that no moving box travels more than ``2 * MOVING_MARGIN`` over one.
Each piece is then the sub-segment its instants cover, checked certified (``Scene.segment_valid``)
against the obstacles at the piece's middle instant, each moving box grown by how far it
travels in half the piece. That grown box holds the box at every instant of the piece, and the
certified check covers every configuration of the sub-segment. So a valid move is free at
every instant of [t0, t1], whatever the timing inside a piece.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from mammrl.scene.layouts import MOVING_MARGIN
from mammrl.scene.motion import EpisodeMotion
from mammrl.scene.scene import Scene

__all__ = [
    "NOISE_SIGMAS",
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
    if scene.use_compiled:
        ok = scene.compiled.segment_valid(lo, hi, max_step, obstacles=rows)
    else:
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
