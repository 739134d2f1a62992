"""Layouts: the randomised obstacles of a scene as numbers, and the distribution they come from.

A layout is a float array ``(K, 9)``, one row per randomised obstacle in the scene file's
order (``SceneSpec.randomised``): centre xyz, full size xyz, URDF rpy (metres, radians;
:data:`~mammrl.scene.spec.LAYOUT_PARAMS`), or ``(B, K, 9)``, one layout per query. A scene
file declares each randomised parameter's range (``random:`` of an obstacle,
:mod:`mammrl.scene.spec`); every other parameter stays at its nominal value. The
distribution is uniform and independent per range; a tied parameter equals its partner.

:class:`LayoutSpace` samples layouts, checks them (shape, NaN, sizes, the declared ranges)
and turns them into box poses for the checkers; the networks read the drawn parameters
(``free``) scaled to [-1, 1] by their ranges (:class:`mammrl.agents.networks.GoalInput`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from mammrl.errors import UserError
from mammrl.scene.motion import EpisodeMotion, _terms, rows_at, velocities_at
from mammrl.scene.spec import LAYOUT_PARAMS, ObstacleSpec, SceneSpec, rpy_matrix

__all__ = ["MOVING_MARGIN", "LayoutError", "LayoutSpace", "per_query", "rpy_matrices"]

#: how far (in the layout's units) a value may stray past its declared range and still count
#: as inside it: float32 round trips of a drawn value
_TOLERANCE = 1e-6
#: metres: how much a check over a time interval may grow a moving box's half sizes (its
#: travel over the interval, :mod:`mammrl.scene.spacetime`); its reach includes them
MOVING_MARGIN = 0.01


class LayoutError(UserError):
    """A layout is malformed (shape, NaN, a size <= 0) or outside the scene's declared ranges."""


def per_query(t: torch.Tensor, batch: int | None, expected: str) -> torch.Tensor:
    """(B, K, 9) rows, one per query: one row repeated for every one of ``batch`` queries, or
    ``batch`` rows; any other count is a :class:`LayoutError` (``expected``: its start)."""
    if batch is None:
        return t
    if len(t) == 1 and batch != 1:
        t = t.expand(batch, -1, -1)
    if len(t) != batch:
        raise LayoutError(f"{expected} or {batch} (one per query), got {len(t)}")
    return t


def rpy_matrices(rpy: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations of URDF roll-pitch-yaw angles (..., 3): Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy.unbind(-1)
    cr, sr, cp, sp, cy, sy = r.cos(), r.sin(), p.cos(), p.sin(), y.cos(), y.sin()
    rows = (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )
    return torch.stack([torch.stack(row, -1) for row in rows], -2)


class LayoutSpace:
    """The layout distribution of a scene: ``K`` randomised or moving obstacles, their ranges
    and ties. A moving obstacle's centre ranges over its path's box (its other parameters are
    fixed); a layout drawn by :meth:`sample` puts it on its path at t = 0 with a drawn phase."""

    def __init__(self, spec: SceneSpec):
        self.scene, self.obstacles = spec.name, spec.randomised
        if not self.obstacles:
            raise ValueError(f"scene {spec.name!r} has no randomised obstacle (no 'random:' in its file)")
        self.names = [spec.obstacles[i].name for i in self.obstacles]
        k = len(self.obstacles)
        self.nominal = np.array([spec.obstacles[i].nominal for i in self.obstacles], dtype=np.float64)
        self.low, self.high = self.nominal.copy(), self.nominal.copy()
        self.source = np.tile(np.arange(9), (k, 1))  # the parameter whose draw each one takes
        self.free = np.zeros((k, 9), dtype=bool)  # drawn parameters (not fixed, not tied)
        index = {name: j for j, name in enumerate(LAYOUT_PARAMS)}
        for row, i in enumerate(self.obstacles):
            for name, low, high, tie in spec.obstacles[i].random:
                j = index[name]
                self.low[row, j], self.high[row, j] = low, high
                if tie:
                    self.source[row, j] = index[tie]
                else:
                    self.free[row, j] = True
        #: per row its motion (None: not moving), and the range its phase is drawn from
        self.motions = [spec.obstacles[i].motion for i in self.obstacles]
        self.moving = [row for row, m in enumerate(self.motions) if m is not None]
        self.phase_low = np.array([m.phase[0] if m else 0.0 for m in self.motions])
        self.phase_high = np.array([m.phase[1] if m else 0.0 for m in self.motions])
        for row in self.moving:
            lo, hi = self.motions[row].envelope(tuple(self.nominal[row, 0:3]))
            self.low[row, 0:3], self.high[row, 0:3] = lo, hi
            self.free[row, 0:3] = hi - lo > _TOLERANCE
        self.shape = (k, 9)
        #: the moving rows' paths in closed form, about their file centres: (a, b, c) (M, 3) each,
        #: as :class:`~mammrl.scene.motion.EpisodeMotion`'s, angular rates (M,) and speed bounds (M,)
        terms = [
            _terms(self.motions[r], torch.as_tensor(self.nominal[r, 0:3], device="cpu")) for r in self.moving
        ]
        self.path_terms = tuple(np.array([t[j].numpy() for t in terms]).reshape(-1, 3) for j in range(3))
        self.path_rates = np.array([2 * math.pi / self.motions[r].period for r in self.moving])
        self.path_speeds = np.array(
            [self.motions[r].max_speed(tuple(self.nominal[r, 0:3])) for r in self.moving]
        )

    @property
    def num_features(self) -> int:
        """How many numbers :meth:`features` gives per layout: the drawn parameters."""
        return int(self.free.sum())

    def describe(self) -> list[str]:
        """One line per randomised parameter: ``post.x ~ U[0.15, 0.35]``, ``post.sy = post.sx``."""
        out = []
        for row, name in enumerate(self.names):
            motion = self.motions[row]
            if motion is not None:
                what = (
                    f"±{motion.amplitude:.4g} m along {[round(x, 4) for x in motion.axis]}"
                    if motion.kind == "sine"
                    else f"r = {motion.radius(tuple(self.nominal[row, 0:3])):.4g} m "
                    f"about {list(motion.pivot)}"
                )
                low, high = self.phase_low[row], self.phase_high[row]
                phase = f"{low:.4g}" if low == high else f"~ U[{low:.4g}, {high:.4g}]"
                out.append(f"{name} moves: {motion.kind} {what}, period {motion.period:.4g} s, phase {phase}")
                continue
            for j, param in enumerate(LAYOUT_PARAMS):
                if self.free[row, j]:
                    out.append(f"{name}.{param} ~ U[{self.low[row, j]:.4g}, {self.high[row, j]:.4g}]")
                elif self.source[row, j] != j:
                    out.append(f"{name}.{param} = {name}.{LAYOUT_PARAMS[self.source[row, j]]}")
        return out

    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """(n, K, 9) float64 layouts drawn from the distribution (on the generator's device)."""
        device = generator.device if generator is not None else torch.device("cpu")
        low = torch.as_tensor(self.low, device=device)
        high = torch.as_tensor(self.high, device=device)
        u = torch.rand((n, *self.shape), generator=generator, device=device, dtype=torch.float64)
        drawn = low + u * (high - low)
        src = torch.as_tensor(self.source, device=device)
        rows = torch.arange(self.shape[0], device=device).unsqueeze(-1)
        out = drawn[:, rows, src]  # a tied parameter takes its partner's draw
        if self.moving:
            t = torch.zeros(n, dtype=torch.float64, device=device)
            out = self.at(t, self.sample_phases(n, generator), out)
        return out

    def sample_phases(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """(n, K) float64 phases (rad) drawn per episode: each moving row's uniform in its
        range, 0 for the others."""
        device = generator.device if generator is not None else torch.device("cpu")
        low = torch.as_tensor(self.phase_low, device=device)
        high = torch.as_tensor(self.phase_high, device=device)
        u = torch.rand((n, self.shape[0]), generator=generator, device=device, dtype=torch.float64)
        return low + u * (high - low)

    def at(self, t: Any, phase: Any = None, layout: Any = None) -> torch.Tensor:
        """(B, K, 9) float64 layouts at times ``t`` (s; a number or (B,)): each moving row on its
        path with phases ``phase`` ((K,) or (B, K); None: each range's low end), the other rows
        those of ``layout`` ((K, 9) or (B, K, 9); None: the nominal boxes)."""
        t, phase, base = self._at_inputs(t, phase, layout)
        return rows_at(self.motions, base, t, phase)

    def phases(self, phase: Any, n: int) -> np.ndarray:
        """``phase`` as (n, K) float64 phases, one row per query or episode: (K,) is every
        row's, None each range's low end; a ``ValueError`` names a wrong shape or NaN."""
        k = self.shape[0]
        if torch.is_tensor(phase):
            phase = phase.detach().cpu().numpy()
        p = np.array(self.phase_low if phase is None else phase, dtype=np.float64)
        if p.shape == (k,):
            p = np.broadcast_to(p, (n, k))
        if p.shape != (n, k) or not np.isfinite(p).all():
            raise ValueError(
                f"phase must be finite, of shape ({k},) or ({n}, {k}), got "
                f"{p.shape}{'' if np.isfinite(p).all() else ' with NaN or inf'}"
            )
        return np.array(p)

    def sensed_phases(self, rows: Any, velocities: Any) -> np.ndarray:
        """(B, K) the phases at which each moving row of ``rows`` (B, K, 9) with centre velocities
        ``velocities`` (B, K, 3) is at t = 0: what an executor that sees the obstacles now plans
        with (the world now is the world at t = 0 with these phases). A least-squares fit of
        cos u and sin u to the centre's displacement and velocity (0 for fixed rows)."""
        r = np.asarray(rows, dtype=np.float64)
        v = np.asarray(velocities, dtype=np.float64)
        out = np.zeros(r.shape[:2])
        for i, row in enumerate(self.moving):
            a, b, c = (terms[i] for terms in self.path_terms)
            omega = self.path_rates[i]
            m = np.concatenate([np.stack([a, b], 1), np.stack([b, -a], 1)])  # (6, 2)
            y = np.concatenate([r[:, row, 0:3] - self.nominal[row, 0:3] - c, v[:, row] / omega], 1)  # (B, 6)
            cs = np.linalg.lstsq(m, y.T, rcond=None)[0]  # (2, B)
            out[:, row] = np.arctan2(cs[1], cs[0])
        return out

    def episode(self, phase: Any = None, layout: Any = None) -> EpisodeMotion:
        """One episode's rows in closed form (:class:`~mammrl.scene.motion.EpisodeMotion`):
        ``episode(t)`` equals ``at(t, phase, layout)`` for phases (K,) and a layout (K, 9)."""
        _, p, base = self._at_inputs(0.0, phase, layout)
        if len(p) != 1:
            raise LayoutError(f"one episode takes one phase row and one layout, got {len(p)}")
        return EpisodeMotion(self.motions, base[0].cpu().numpy(), p[0].cpu().numpy())

    def velocities(self, t: Any, phase: Any = None, layout: Any = None) -> torch.Tensor:
        """(B, K, 3) float64 m/s: each row's centre velocity at times ``t`` (0 for a fixed row)."""
        t, phase, base = self._at_inputs(t, phase, layout)
        return velocities_at(self.motions, base, t, phase)

    def _at_inputs(self, t: Any, phase: Any, layout: Any) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        base = (
            torch.as_tensor(self.nominal, device="cpu")
            if layout is None
            else layout.to(torch.float64)
            if torch.is_tensor(layout)
            else self.as_tensor(layout, "layout")
        )
        tt = torch.as_tensor(t, dtype=torch.float64, device=base.device).reshape(-1)
        if not bool(torch.isfinite(tt).all()):
            raise LayoutError(f"t must be finite times in seconds, got {tt.tolist()[:10]}")
        p = self.phase_low if phase is None else phase
        p = torch.as_tensor(p, dtype=torch.float64, device=base.device)
        p = p.reshape(1, -1) if p.dim() <= 1 else p
        if p.shape[-1] != self.shape[0] or not bool(torch.isfinite(p).all()):
            raise LayoutError(
                f"phase must be finite angles (rad) of shape ({self.shape[0]},) or (B, {self.shape[0]}): "
                f"one per layout row {self.names}; got {tuple(p.shape)}"
            )
        b = max(len(tt), len(p), len(base) if base.dim() == 3 else 1)
        try:
            tt, p, base = tt.expand(b), p.expand(b, -1), base.expand(b, *self.shape).clone()
        except RuntimeError:
            raise LayoutError(
                f"t ({len(tt)}), phase ({len(p)}) and layout must each give one value or one per query ({b})"
            ) from None
        base[:, self.moving, 0:3] = torch.as_tensor(self.nominal[self.moving, 0:3], device=base.device)
        return tt, p, base  # a moving row's path is about its file centre, whatever ``layout`` says

    def sample_free(
        self, n: int, generator: torch.Generator, blocked: Callable[[torch.Tensor], torch.Tensor]
    ) -> np.ndarray:
        """(n, K, 9) float64 layouts drawn as :meth:`sample` draws them, where each draw that
        ``blocked`` (bool (B,) of layouts (B, K, 9)) refuses is drawn again."""
        out = self.sample(n, generator)
        for _ in range(1000):
            bad = blocked(out)
            if not bool(bad.any()):
                return out.cpu().numpy()
            out[bad] = self.sample(int(bad.sum()), generator)
        raise RuntimeError(
            f"scene {self.scene!r}: layouts keep meeting the arms' fixed boxes after 1000 draws"
        )

    def fixed_spec(self, spec: SceneSpec, layout: Any) -> SceneSpec:
        """``spec`` with its randomised obstacles fixed at one layout (K, 9): the scene of one
        workcell (``Scene.with_obstacles``)."""
        t = self.as_tensor(layout, "with_obstacles: layout")
        if len(t) != 1:
            raise LayoutError(f"with_obstacles takes one layout, shape {self.shape}, got {len(t)}")
        obstacles = list(spec.obstacles)
        for row, i in enumerate(self.obstacles):
            v = t[0, row].tolist()
            rot = tuple(tuple(float(x) for x in r) for r in rpy_matrix(*v[6:9]))
            obstacles[i] = ObstacleSpec(obstacles[i].name, tuple(v[0:3]), tuple(v[3:6]), rot)
        return dataclasses.replace(spec, obstacles=tuple(obstacles))

    def as_tensor(
        self,
        layout: Any,
        name: str = "obstacles",
        dtype=torch.float64,
        device="cpu",
        batch: int | None = None,
    ) -> torch.Tensor:
        """``layout`` as a (B, K, 9) tensor (a (K, 9) layout as B = 1), after the checks that
        hold for any box: the shape, finite values, sizes > 0. With ``batch``, one layout is
        repeated for every one of ``batch`` queries, and any other count than 1 or ``batch``
        is an error. Raises :class:`LayoutError`."""
        try:
            t = layout if torch.is_tensor(layout) else torch.from_numpy(np.array(layout, dtype=np.float64))
        except (TypeError, ValueError):
            raise LayoutError(
                f"{name} must be a float array of shape {self.shape} or (B, *{self.shape}), "
                f"got {layout!r:.80}"
            ) from None
        if t.dim() == 2:
            t = t.unsqueeze(0)
        k = self.shape[0]
        if t.dim() != 3 or tuple(t.shape[1:]) != self.shape:
            raise LayoutError(
                f"{name} must have shape ({k}, 9) or (B, {k}, 9): one row per randomised obstacle "
                f"{self.names}, each centre xyz, size xyz, rpy; got {tuple(t.shape)}"
            )
        t = t.to(dtype=torch.float64)
        bad = ~torch.isfinite(t).reshape(len(t), -1).all(-1)
        if bool(bad.any()):
            rows = torch.nonzero(bad).flatten()[:10].tolist()
            raise LayoutError(f"{name}: layout rows {rows} contain NaN or inf (first: {t[rows[0]].tolist()})")
        small = ~(t[..., 3:6] > 0).reshape(len(t), -1).all(-1)
        if bool(small.any()):
            rows = torch.nonzero(small).flatten()[:10].tolist()
            raise LayoutError(
                f"{name}: layout rows {rows} have a box size <= 0 (first: {t[rows[0]].tolist()})"
            )
        return per_query(t, batch, f"{name}: expected one layout").to(dtype=dtype, device=device)

    def outside(self, layout: torch.Tensor) -> torch.Tensor:
        """bool (B, K, 9): the values outside their declared ranges (a fixed parameter's range
        is its nominal value, a tied one's its partner's value), for a (B, K, 9) tensor."""
        t = layout.to(torch.float64)
        low = torch.as_tensor(self.low, device=t.device)
        high = torch.as_tensor(self.high, device=t.device)
        out = (t < low - _TOLERANCE) | (t > high + _TOLERANCE)
        src = torch.as_tensor(self.source, device=t.device)
        rows = torch.arange(self.shape[0], device=t.device).unsqueeze(-1)
        return out | ((t - t[:, rows, src]).abs() > _TOLERANCE)

    def _checked_fast(
        self, layout: Any, allow_outside: bool, batch: int | None
    ) -> tuple[torch.Tensor, np.ndarray] | None:
        """:meth:`check` of a well-formed CPU layout in numpy (a planner checks one per query); None
        where the tensor path must run, for its conversions or for its error's message."""
        if torch.is_tensor(layout):
            if layout.device.type != "cpu":
                return None
            layout = layout.detach().numpy()
        if not isinstance(layout, np.ndarray) or layout.ndim not in (2, 3) or layout.shape[-2:] != self.shape:
            return None
        arr = np.asarray(layout, dtype=np.float64).reshape(-1, *self.shape)
        if batch is not None and len(arr) != batch:
            if len(arr) != 1:
                return None
            arr = np.repeat(arr, batch, axis=0)
        if not (np.isfinite(arr).all() and (arr[..., 3:6] > 0).all()):
            return None
        rows = np.arange(self.shape[0])[:, None]
        out = (arr < self.low - _TOLERANCE) | (arr > self.high + _TOLERANCE)
        out |= np.abs(arr - arr[:, rows, self.source]) > _TOLERANCE
        outside = out.reshape(len(arr), -1).any(-1)
        if outside.any() and not allow_outside:
            return None
        return torch.from_numpy(np.array(arr)), outside

    def check(
        self, layout: Any, allow_outside: bool = False, name: str = "obstacles", batch: int | None = None
    ) -> tuple[torch.Tensor, np.ndarray]:
        """(the layout as a float64 (B, K, 9) tensor, bool (B,) rows outside the distribution);
        ``batch`` as in :meth:`as_tensor`.

        A row outside the declared ranges is an error naming the rows and the first bad value,
        unless ``allow_outside`` (planning outside the trained distribution), when it is flagged.
        """
        fast = self._checked_fast(layout, allow_outside, batch)
        if fast is not None:
            return fast
        t = self.as_tensor(layout, name, batch=batch)
        out = self.outside(t)
        rows = out.reshape(len(t), -1).any(-1)
        if bool(rows.any()) and not allow_outside:
            bad = torch.nonzero(rows).flatten()[:10].tolist()
            k, j = (int(x) for x in torch.nonzero(out[bad[0]])[0])
            value, low, high = float(t[bad[0], k, j]), self.low[k, j], self.high[k, j]
            want = (
                f"the declared range [{low:.6g}, {high:.6g}]"
                if self.free[k, j]
                else f"{self.names[k]}.{LAYOUT_PARAMS[self.source[k, j]]} (tied)"
                if self.source[k, j] != j
                else f"the fixed value {low:.6g}"
            )
            raise LayoutError(
                f"{name}: layout rows {bad} are outside the scene's distribution: row {bad[0]} has "
                f"{self.names[k]}.{LAYOUT_PARAMS[j]} = {value:.6g}, expected {want}; "
                "pass allow_outside=True to plan outside the trained distribution anyway"
            )
        return t, rows.cpu().numpy()

    @staticmethod
    def boxes(layout: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """World centres (B, K, 3), rotations (B, K, 3, 3) and half sizes (B, K, 3) of layouts."""
        return layout[..., 0:3], rpy_matrices(layout[..., 6:9]), layout[..., 3:6] / 2

    def reach(self) -> tuple[np.ndarray, np.ndarray]:
        """(K, 3) lo and hi: world AABBs that hold each randomised box for every layout of the
        distribution (its centre's range, padded by its largest half diagonal), a moving box
        also grown by ``MOVING_MARGIN``."""
        centre_lo, centre_hi = self.low[:, 0:3], self.high[:, 0:3]
        half = self.high[:, 3:6] / 2
        half[self.moving] += MOVING_MARGIN
        radius = np.linalg.norm(half, axis=-1, keepdims=True)
        return centre_lo - radius, centre_hi + radius
