"""Moving obstacles: where a box is at time t, how fast it goes, and the space it sweeps.

A scene file gives an obstacle an optional ``motion`` (:class:`MotionSpec`, parsed in
:mod:`mammrl.scene.spec`); the box translates and keeps its orientation:

- ``sine``: along ``axis`` (a unit vector), ``centre + axis * amplitude * sin(2 pi t / period + phase)``;
- ``circle``: about the line through ``pivot`` along ``axis``, ``pivot + Rot(axis, 2 pi t / period + phase)
  (centre - pivot)``: an orbit of radius the centre's distance from that line.

At ``t = 0`` and ``phase = 0`` the box is where the file puts it. ``phase`` is a range drawn
per episode (a fixed phase: low = high). A moving obstacle is a row of the scene's layout
(:mod:`mammrl.scene.layouts`): :func:`rows_at` turns times and phases into those rows, so
every checker takes the obstacles at time t as it takes any layout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

__all__ = ["MOTION_KINDS", "EpisodeMotion", "MotionSpec", "rows_at", "velocities_at"]

#: the kinds of motion a scene file may give, with the fields each needs besides the common ones
MOTION_KINDS = {"sine": ("axis", "amplitude"), "circle": ("axis", "pivot")}


@dataclass(frozen=True)
class MotionSpec:
    """A periodic translation of one obstacle (see the module docstring)."""

    kind: str
    axis: tuple[float, float, float]  # unit vector: sine's direction, circle's orbit axis
    period: float  # seconds, > 0
    phase: tuple[float, float]  # rad: [low, high], drawn per episode (low == high: fixed)
    amplitude: float = 0.0  # sine: metres either way from the centre
    pivot: tuple[float, float, float] = (0.0, 0.0, 0.0)  # circle: a point on the orbit's axis

    def radius(self, center: tuple[float, float, float]) -> float:
        """Metres from the centre's path to its middle: sine's amplitude, circle's orbit radius."""
        if self.kind == "sine":
            return self.amplitude
        r = np.subtract(center, self.pivot)
        n = np.asarray(self.axis)
        return float(np.linalg.norm(r - (r @ n) * n))

    def max_speed(self, center: tuple[float, float, float]) -> float:
        """m/s: the largest speed of any point of the box (it translates: its centre's)."""
        return 2 * math.pi * self.radius(center) / self.period

    def envelope(self, center: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
        """(3,) lo and hi of the centre's path: the box's centre never leaves [lo, hi]."""
        c, n = np.asarray(center, dtype=np.float64), np.asarray(self.axis, dtype=np.float64)
        if self.kind == "sine":
            half = self.amplitude * np.abs(n)
            return c - half, c + half
        r = c - np.asarray(self.pivot)
        mid = np.asarray(self.pivot) + (r @ n) * n  # the orbit's centre
        half = self.radius(center) * np.sqrt(np.clip(1 - n * n, 0.0, 1.0))
        return mid - half, mid + half


def _angle(motion: MotionSpec, t: torch.Tensor, phase: torch.Tensor) -> torch.Tensor:
    return 2 * math.pi * t / motion.period + phase


def _terms(motion: MotionSpec, center: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(a, b, c), each (..., 3): the centre's displacement at angle u is a cos u + b sin u + c."""
    n = torch.as_tensor(motion.axis, dtype=center.dtype, device=center.device).expand_as(center)
    if motion.kind == "sine":
        zero = torch.zeros_like(center)
        return zero, motion.amplitude * n, zero
    r = center - torch.as_tensor(motion.pivot, dtype=center.dtype, device=center.device)
    perp = r - (r * n).sum(-1, keepdim=True) * n  # Rodrigues: perp turns about n, the rest stays
    return perp, torch.linalg.cross(n, perp), -perp


def rows_at(
    motions: list[MotionSpec | None], nominal: torch.Tensor, t: torch.Tensor, phase: torch.Tensor
) -> torch.Tensor:
    """(B, K, 9) layout rows at times ``t`` (B,) with per-episode phases ``phase`` (B, K):
    ``nominal`` (K, 9) or (B, K, 9) with each moving row's centre displaced by its motion; rows
    whose motion is None stay as they are."""
    rows = nominal.expand(len(t), *nominal.shape[-2:]).clone()
    for k, motion in enumerate(motions):
        if motion is not None:
            u = _angle(motion, t.to(rows.dtype), phase[:, k].to(rows.dtype)).unsqueeze(-1)
            a, b, c = _terms(motion, rows[:, k, 0:3])
            rows[:, k, 0:3] += a * torch.cos(u) + b * torch.sin(u) + c
    return rows


def velocities_at(
    motions: list[MotionSpec | None], nominal: torch.Tensor, t: torch.Tensor, phase: torch.Tensor
) -> torch.Tensor:
    """(B, K, 3) m/s: each row's centre velocity at times ``t`` (B,), phases (B, K); 0 for fixed rows."""
    rows = nominal.expand(len(t), *nominal.shape[-2:])
    out = torch.zeros(*rows.shape[:-1], 3, dtype=rows.dtype, device=rows.device)
    for k, motion in enumerate(motions):
        if motion is not None:
            u = _angle(motion, t.to(rows.dtype), phase[:, k].to(rows.dtype)).unsqueeze(-1)
            a, b, _ = _terms(motion, rows[:, k, 0:3])
            out[:, k] = (2 * math.pi / motion.period) * (b * torch.cos(u) - a * torch.sin(u))
    return out


class EpisodeMotion:
    """One episode's layout rows in closed form, in numpy: ``motion(t)`` is ``rows_at`` for
    the times ``t`` (T,) with this episode's base rows (K, 9) and phases (K,), without the
    tensor calls that dominate when a sampling planner asks one instant at a time."""

    def __init__(self, motions: list[MotionSpec | None], base: np.ndarray, phase: np.ndarray):
        self.base = np.array(base, dtype=np.float64).reshape(len(motions), 9)
        self.rows = [k for k, m in enumerate(motions) if m is not None]
        centre = torch.as_tensor(self.base[self.rows, 0:3])
        terms = [_terms(motions[k], centre[i]) for i, k in enumerate(self.rows)]
        self.a, self.b, self.c = (np.stack([t[j].numpy() for t in terms]) for j in range(3))  # (M, 3)
        self.omega = np.array([2 * math.pi / motions[k].period for k in self.rows])
        self.phase = np.asarray(phase, dtype=np.float64).reshape(-1)[self.rows]
        self._tables: tuple | None = None  # the compiled check's tables, built on first use

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        u = (self.omega * tt[:, None] + self.phase)[..., None]  # (T, M, 1), as _angle
        out = np.repeat(self.base[None], len(tt), axis=0)
        out[:, self.rows, 0:3] += self.a * np.cos(u) + self.b * np.sin(u) + self.c
        return out
