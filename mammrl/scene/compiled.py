"""The scene's checks compiled with numba, for one configuration or a few at a time.

The torch checker (:class:`~mammrl.scene.Scene`) is built for batches: at batch 1 its cost is
Python and dispatch overhead, hundreds of microseconds per call. A planner that checks one
move, one edge or one OMPL state at a time wants microseconds. :class:`CompiledChecker`
computes the same thing in one compiled loop per configuration: forward kinematics, then per
checked pair an AABB test and the 15-axis separating-axis test (the same eps as the torch
checker), stopping at the first intersecting pair. Segments follow ``Scene.segment_valid``'s
rules (the same intervals, margins and pairs when certified, the same points when not), depth
first, and stop at the first failure: when certified, also at an interval whose midpoint itself
collides, which the rule would refuse anyway (:func:`_segment`).

It computes in float64, where a torch scene computes in its own dtype (float32 by default):
the two can differ on configurations within rounding of touching.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numba
import numpy as np
import torch

from mammrl.scene.tables import MAX_SWEEP_MARGIN, ROUNDING_MARGIN, SceneTables
from mammrl.validation import check_segments

__all__ = ["CompiledChecker"]

#: Intervals the certified bisection keeps pending: one more for every halving whose left half
#: it enters first. Elsewhere float64 ends a descent within ~60 halvings (the interval's ends
#: meet), so only one towards t = 0 (a segment that starts in contact, or within rounding of
#: one) can fill it; a segment that would need more is refused.
STACK_DEPTH = 128
#: the certified rule's coarsest checked level is at most this deep (2**12 intervals): beyond
#: it, intervals are halved depth first as usual
_MAX_LEVEL = 12


@numba.njit(cache=True, fastmath=False)
def _boxes(q, geo, pos, rot, bc, br):
    """World frames (pos, rot) and world boxes (bc, br) for configuration q (``geo``: the
    checker's frame and box tables)."""
    f_parent, f_t, f_pre, f_post, f_joint, b_frame, b_centre, b_static, s_centre, s_rot = geo
    for f in range(f_parent.shape[0]):
        p = f_parent[f]
        for i in range(3):
            if p < 0:
                pos[f, i] = f_t[f, i]
            else:
                pos[f, i] = (
                    pos[p, i] + rot[p, i, 0] * f_t[f, 0] + rot[p, i, 1] * f_t[f, 1] + rot[p, i, 2] * f_t[f, 2]
                )
        for i in range(3):
            for j in range(3):
                if p < 0:
                    rot[f, i, j] = f_pre[f, i, j]
                else:
                    rot[f, i, j] = (
                        rot[p, i, 0] * f_pre[f, 0, j]
                        + rot[p, i, 1] * f_pre[f, 1, j]
                        + rot[p, i, 2] * f_pre[f, 2, j]
                    )
        k = f_joint[f]
        if k >= 0:
            c, s = math.cos(q[k]), math.sin(q[k])
            for i in range(3):  # R <- R Rz(q) Pᵀ
                x, y = rot[f, i, 0], rot[f, i, 1]
                rot[f, i, 0], rot[f, i, 1] = c * x + s * y, c * y - s * x
            for i in range(3):
                r0, r1, r2 = rot[f, i, 0], rot[f, i, 1], rot[f, i, 2]
                for j in range(3):
                    rot[f, i, j] = r0 * f_post[f, 0, j] + r1 * f_post[f, 1, j] + r2 * f_post[f, 2, j]
    for b in range(b_frame.shape[0]):
        if b_static[b]:
            for i in range(3):
                bc[b, i] = s_centre[b, i]
                for j in range(3):
                    br[b, i, j] = s_rot[b, i, j]
            continue
        f = b_frame[b]
        for i in range(3):
            bc[b, i] = (
                pos[f, i]
                + rot[f, i, 0] * b_centre[b, 0]
                + rot[f, i, 1] * b_centre[b, 1]
                + rot[f, i, 2] * b_centre[b, 2]
            )
            for j in range(3):
                br[b, i, j] = rot[f, i, j]


@numba.njit(cache=True, fastmath=False)
def _obb(ca, ra, ha, cb, rb, hb, eps):
    """The 15-axis separating-axis test (mammrl.scene.collision.obb_intersect, one pair)."""
    r = np.empty((3, 3))
    ar = np.empty((3, 3))
    t = np.empty(3)
    d0, d1, d2 = cb[0] - ca[0], cb[1] - ca[1], cb[2] - ca[2]
    for i in range(3):
        t[i] = ra[0, i] * d0 + ra[1, i] * d1 + ra[2, i] * d2
        for j in range(3):
            r[i, j] = ra[0, i] * rb[0, j] + ra[1, i] * rb[1, j] + ra[2, i] * rb[2, j]
            ar[i, j] = abs(r[i, j]) + eps
    for i in range(3):
        if abs(t[i]) > ha[i] + hb[0] * ar[i, 0] + hb[1] * ar[i, 1] + hb[2] * ar[i, 2]:
            return False
    for j in range(3):
        tb = r[0, j] * t[0] + r[1, j] * t[1] + r[2, j] * t[2]
        if abs(tb) > ha[0] * ar[0, j] + ha[1] * ar[1, j] + ha[2] * ar[2, j] + hb[j]:
            return False
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            rad = ha[i1] * ar[i2, j] + ha[i2] * ar[i1, j] + hb[j1] * ar[i, j2] + hb[j2] * ar[i, j1]
            if abs(t[i2] * r[i1, j] - t[i1] * r[i2, j]) > rad:
                return False
    return True


@numba.njit(cache=True, fastmath=False)
def _collides(bc, br, half, margin, pa, pb, eps, ha, hb):
    """Whether any pair (pa, pb) of boxes (bc, br; half sizes + margin) intersects."""
    for p in range(pa.shape[0]):
        a, b = pa[p], pb[p]
        for i in range(3):
            ha[i] = half[a, i] + margin[a]
            hb[i] = half[b, i] + margin[b]
        apart = False
        for i in range(3):  # world AABBs
            ea = abs(br[a, i, 0]) * ha[0] + abs(br[a, i, 1]) * ha[1] + abs(br[a, i, 2]) * ha[2]
            eb = abs(br[b, i, 0]) * hb[0] + abs(br[b, i, 1]) * hb[1] + abs(br[b, i, 2]) * hb[2]
            if abs(bc[a, i] - bc[b, i]) > ea + eb + 1e-5:
                apart = True
                break
        if not apart and _obb(bc[a], br[a], ha, bc[b], br[b], hb, eps):
            return True
    return False


@numba.njit(cache=True, fastmath=False)
def _inside(q, low, high):
    for j in range(q.shape[0]):
        if not (q[j] > low[j] and q[j] < high[j]):
            return False
    return True


@numba.njit(cache=True)
def _workspace(geo, dof):
    """Scratch arrays of one kernel call: frames, boxes, two half-size triples, a configuration."""
    nf, nb = geo[0].shape[0], geo[5].shape[0]
    return (
        np.empty((nf, 3)),
        np.empty((nf, 3, 3)),
        np.empty((nb, 3)),
        np.empty((nb, 3, 3)),
        np.empty(3),
        np.empty(3),
        np.empty(dof),
    )


@numba.njit(cache=True)
def _hits(q, geo, work, half, margin, pa, pb, eps):
    """Whether configuration q, its moving boxes inflated by ``margin``, has a checked pair
    that intersects."""
    pos, rot, bc, br, ha, hb = work[0], work[1], work[2], work[3], work[4], work[5]
    _boxes(q, geo, pos, rot, bc, br)
    return _collides(bc, br, half, margin, pa, pb, eps, ha, hb)


@numba.njit(cache=True)
def set_layout(n, geo, half, lay):
    """Row n's randomised obstacles into the static boxes (``geo``'s and ``half``'s own copies):
    ``lay`` = (their box indices (R,), layouts (N, R, 9) or (1, R, 9) for every row: centre,
    full size, URDF rpy, whose rotation is Rz(yaw) Ry(pitch) Rx(roll))."""
    boxes, layouts = lay
    row = n if layouts.shape[0] > 1 else 0
    s_centre, s_rot = geo[8], geo[9]
    for r in range(boxes.shape[0]):
        b, v = boxes[r], layouts[row, r]
        for i in range(3):
            s_centre[b, i] = v[i]
            half[b, i] = v[3 + i] / 2
        cr, sr = math.cos(v[6]), math.sin(v[6])
        cp, sp = math.cos(v[7]), math.sin(v[7])
        cy, sy = math.cos(v[8]), math.sin(v[8])
        s_rot[b, 0, 0], s_rot[b, 0, 1], s_rot[b, 0, 2] = (
            cy * cp,
            cy * sp * sr - sy * cr,
            cy * sp * cr + sy * sr,
        )
        s_rot[b, 1, 0], s_rot[b, 1, 1], s_rot[b, 1, 2] = (
            sy * cp,
            sy * sp * sr + cy * cr,
            sy * sp * cr - cy * sr,
        )
        s_rot[b, 2, 0], s_rot[b, 2, 1], s_rot[b, 2, 2] = -sp, cp * sr, cp * cr


@numba.njit(cache=True)
def _valid_many(qs, low, high, geo, half, pa, pb, eps, lay, out):
    work = _workspace(geo, qs.shape[1])
    margin = np.zeros(geo[5].shape[0])
    for n in range(qs.shape[0]):
        if lay[0].shape[0]:
            set_layout(n, geo, half, lay)
        out[n] = _inside(qs[n], low, high) and not _hits(qs[n], geo, work, half, margin, pa, pb, eps)


@numba.njit(cache=True)
def _point_at(a, b, t, q):
    for j in range(q.shape[0]):
        q[j] = a[j] + t * (b[j] - a[j])
    return q


@numba.njit(cache=True)
def _segment(a, b, max_step, certified, cap, rounding, lever, low, high, geo, half, pa, pb, eps, work, depth):
    """``Scene.segment_valid`` of one segment a -> b: the certified rule depth first (an
    interval stack), or the evenly spaced points coarse to fine; each stops at its first
    failure. The certified rule stops too where an interval's inflated check fails and its
    midpoint itself collides (uninflated, SAT without its eps: a real intersection): every
    interval around that point would fail down to ``max_step`` (their margins cover it, the
    rounding margin included), so the answer is the same, found within a few checks. ``work``:
    :func:`kernel_workspace`'s scratch arrays."""
    b_static = geo[7]
    nb, dof = b_static.shape[0], a.shape[0]
    q, margin, sweep, stack = work[6], work[7], work[8], work[9]
    if not (_inside(a, low, high) and _inside(b, low, high)):  # then every point is (convexity)
        return False
    norm = 0.0
    for j in range(dof):
        norm += (b[j] - a[j]) ** 2
    length = math.sqrt(norm)
    if certified:
        for k in range(nb):
            sweep[k] = 0.0
            for j in range(dof):
                sweep[k] += lever[k, j] * abs(b[j] - a[j])
        # The rule halves every interval whose inflation would exceed cap before checking it: the
        # intervals of the first level within cap are checked in bit-reversed order (spread over
        # the segment first, so a blocked segment fails within a few checks), each then depth first
        # from the stack height the rule's own left-first walk would have (its halvings towards
        # the left above it): the same answer, the depth limit included.
        level, most = -1, math.inf
        while most > cap and level < _MAX_LEVEL:  # the first level whose intervals are within cap
            level += 1
            most = 0.0
            for k in range(nb):
                most = max(most, sweep[k] * (0.5**level / 2) + (0.0 if b_static[k] else rounding))
        if level >= depth:  # the walk down its leftmost interval would pass the depth limit
            return False
        for r in range(1 << level):
            node, pending = 0, 0
            for bit in range(level):  # node: r's bits reversed; pending: its left turns
                node = (node << 1) | ((r >> bit) & 1)
                pending += 1 - ((r >> bit) & 1)
            top = pending
            stack[top, 0], stack[top, 1] = node * 0.5**level, (node + 1) * 0.5**level
            while top >= pending:
                t0, t1 = stack[top, 0], stack[top, 1]
                top -= 1
                width = t1 - t0
                most = 0.0
                for k in range(nb):
                    margin[k] = sweep[k] * (width / 2) + (0.0 if b_static[k] else rounding)
                    most = max(most, margin[k])
                if most <= cap:
                    if not _hits(_point_at(a, b, (t0 + t1) / 2, q), geo, work, half, margin, pa, pb, eps):
                        continue
                    if width * length <= max_step or _collides(
                        work[2], work[3], half, work[10], pa, pb, 0.0, work[4], work[5]
                    ):  # the midpoint itself collides (exact SAT): no interval around it can pass
                        return False
                if top + 2 >= depth:  # deeper than any float resolution needs: refuse
                    return False
                half_t = (t0 + t1) / 2
                stack[top + 1, 0], stack[top + 1, 1] = half_t, t1
                stack[top + 2, 0], stack[top + 2, 1] = t0, half_t
                top += 2
        return True
    for k in range(nb):
        margin[k] = 0.0  # the points alone: no inflation
    n = max(1, int(math.ceil(length / max_step)))
    stride = 1
    while stride * 2 <= n:
        stride *= 2
    first = True
    while stride >= 1:  # coarse to fine: every point once
        for i in range(0, n + 1, stride):
            if not first and i % (2 * stride) == 0:
                continue  # checked at a coarser level
            if _hits(_point_at(a, b, i / n, q), geo, work, half, margin, pa, pb, eps):
                return False
        if first and n % stride != 0:  # the end point, off the coarsest grid
            if _hits(_point_at(a, b, 1.0, q), geo, work, half, margin, pa, pb, eps):
                return False
        first = False
        stride //= 2
    return True


@numba.njit(cache=True)
def kernel_workspace(geo, dof):
    """Scratch arrays of one thread's checks: :func:`_workspace`'s, then the margins and
    sweeps per box, the certified rule's interval stack and a zero margin per box."""
    nb = geo[5].shape[0]
    pos, rot, bc, br, ha, hb, q = _workspace(geo, dof)
    return pos, rot, bc, br, ha, hb, q, np.zeros(nb), np.zeros(nb), np.empty((STACK_DEPTH, 2)), np.zeros(nb)


@numba.njit(cache=True)
def kernel_own_geometry(geo, half):
    """Copies of the parts of ``geo`` and ``half`` that :func:`set_layout` writes (the static
    boxes' centres and rotations, the half sizes), the rest shared: a compiled caller's own
    tables to set layouts into."""
    own = (geo[0], geo[1], geo[2], geo[3], geo[4], geo[5], geo[6], geo[7], geo[8].copy(), geo[9].copy())
    return own, half.copy()


@numba.njit(cache=True)
def kernel_segment(a, b, max_step, certified, tables, geo, half, work):
    """One segment a -> b (float64) by the scene's rule (:meth:`CompiledChecker.segment_valid`),
    for compiled callers: ``tables`` from :meth:`CompiledChecker.kernel_tables`, ``geo`` and
    ``half`` its geometry (or a copy holding a layout), ``work`` from :func:`kernel_workspace`."""
    _, _, low, high, pa, pb, cpa, cpb, eps, lever, cap, rounding = tables
    if certified:
        return _segment(
            a, b, max_step, True, cap, rounding, lever, low, high, geo, half, cpa, cpb, eps, work, STACK_DEPTH
        )
    return _segment(
        a, b, max_step, False, cap, rounding, lever, low, high, geo, half, pa, pb, eps, work, STACK_DEPTH
    )


@numba.njit(cache=True)
def kernel_valid(q, tables, geo, half, work):
    """One configuration (float64) inside the limits and free (:meth:`CompiledChecker.is_valid`),
    for compiled callers (arguments as :func:`kernel_segment`'s)."""
    _, _, low, high, pa, pb, _, _, eps, _, _, _ = tables
    return _inside(q, low, high) and not _hits(q, geo, work, half, work[10], pa, pb, eps)


@numba.njit(cache=True)
def _segments(
    q0, q1, max_step, certified, cap, rounding, lever, low, high, geo, half, pa, pb, eps, lay, depth, out
):
    """``Scene.segment_valid`` per segment (:func:`_segment`), each in its row's layout."""
    work = kernel_workspace(geo, q0.shape[1])
    for s in range(q0.shape[0]):
        if lay[0].shape[0]:
            set_layout(s, geo, half, lay)
        out[s] = _segment(
            q0[s],
            q1[s],
            max_step,
            certified,
            cap,
            rounding,
            lever,
            low,
            high,
            geo,
            half,
            pa,
            pb,
            eps,
            work,
            depth,
        )


class CheckedScene(Protocol):
    """What the checker reads of a :class:`~mammrl.scene.Scene`: its tables, and the numbers
    it holds in its own dtype (the two checkers then test the same boxes)."""

    tables: SceneTables
    dof: int
    eps: float
    joint_low: torch.Tensor
    joint_high: torch.Tensor
    lever_arms: torch.Tensor

    def boxes(self, q: Any) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]: ...


class CompiledChecker:
    """``CompiledChecker(scene).is_valid(q)`` and ``.segment_valid(q0, q1, max_step)`` on
    float64 arrays, (N, dof) or (dof,): the scene's rules (strictly inside the limits, no
    checked pair intersecting; certified segments by default), compiled."""

    def __init__(self, scene: CheckedScene):
        #: the scene's tables: the frame tree walked and the pairs tested (the torch kernel's)
        self.tables = tables = scene.tables
        tree, num_obstacles = tables.frames, len(tables.box_info) - tables.num_arm_boxes
        b_frame = np.concatenate([tree.box_frame, np.full(num_obstacles, -1, dtype=np.int64)])
        b_centre = np.concatenate([tree.box_centre, np.zeros((num_obstacles, 3))])
        static = np.array([info.static for info in tables.box_info])
        centres, rots, half = scene.boxes(np.zeros(scene.dof))  # static boxes' world poses
        self._geo = (
            tree.parent,
            tree.t,
            tree.pre,
            tree.post,
            tree.joint,
            b_frame,
            b_centre,
            static,
            centres.cpu().double().numpy().reshape(-1, 3),
            rots.cpu().double().numpy().reshape(-1, 3, 3),
        )
        self._half = half.cpu().double().numpy()
        self._low = scene.joint_low.cpu().double().numpy()
        self._high = scene.joint_high.cpu().double().numpy()
        self._eps = float(scene.eps)
        self.dof = scene.dof

        def pairs(live):
            # obstacle pairs first: on a workcell they are the likeliest to hit
            order = sorted(live, key=lambda p: not (tables.box_info[p[1]].arm == -1))
            return np.array([p[0] for p in order], dtype=np.int64), np.array(
                [p[1] for p in order], dtype=np.int64
            )

        # a fixed arm box and a randomised obstacle: static within a layout, so the scene's
        # kernels leave them out; here they are two more pairs (an obstacle on a base collides)
        self._pairs = pairs(tables.live_pairs + tables.base_pairs)
        self._certified_pairs = pairs(tables.certified_pairs + tables.base_pairs)
        lever = np.zeros((len(tables.box_info), scene.dof))
        lever[: tables.num_arm_boxes] = scene.lever_arms.cpu().double().numpy()
        self._lever = lever
        self._layout_boxes = np.array(tables.layout_boxes, dtype=np.int64)
        self._no_layout = (np.zeros(0, dtype=np.int64), np.zeros((0, 0, 9)))

    def _tables(self, obstacles, n: int) -> tuple[tuple, np.ndarray, tuple]:
        """The geometry tables and half sizes a call reads, and its per-row layouts: the
        checker's own tables without ``obstacles``, else copies that the kernel overwrites
        row by row with each row's layout ((N, K, 9) or (1, K, 9), :mod:`mammrl.scene.layouts`)."""
        if obstacles is None:
            return self._geo, self._half, self._no_layout
        if not len(self._layout_boxes):
            raise ValueError("this scene has no randomised obstacles: it takes no layout (obstacles=...)")
        lay = np.ascontiguousarray(obstacles, dtype=np.float64)
        if lay.ndim != 3 or lay.shape[0] not in (1, n) or lay.shape[1:] != (len(self._layout_boxes), 9):
            raise ValueError(
                f"obstacles must have shape ({n}, {len(self._layout_boxes)}, 9) or "
                f"(1, {len(self._layout_boxes)}, 9), got {lay.shape}"
            )
        geo = (*self._geo[:8], self._geo[8].copy(), self._geo[9].copy())
        return geo, self._half.copy(), (self._layout_boxes, lay)

    def _q(self, q, name: str) -> tuple[np.ndarray, bool]:
        arr = np.ascontiguousarray(q, dtype=np.float64)
        batched = arr.ndim == 2
        arr = arr.reshape(-1, self.dof) if arr.ndim in (1, 2) and arr.shape[-1] == self.dof else None
        if arr is None:
            raise ValueError(f"{name} must have shape (N, {self.dof}) or ({self.dof},), got {np.shape(q)}")
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} contains NaN or inf")
        return arr, batched

    @property
    def layout_boxes(self) -> np.ndarray:
        """The box indices of the randomised obstacles, in a layout's row order."""
        return self._layout_boxes

    def kernel_tables(self) -> tuple:
        """The checker's tables for compiled callers (:func:`kernel_segment`,
        :func:`kernel_valid`): geometry, half sizes, limits, the pairs checked at points and
        when certified, eps, lever arms and the margins of the certified rule."""
        return (
            self._geo, self._half, self._low, self._high, *self._pairs, *self._certified_pairs,
            self._eps, self._lever, MAX_SWEEP_MARGIN, ROUNDING_MARGIN,
        )  # fmt: skip

    def is_valid(self, q, obstacles=None) -> np.ndarray:
        """bool (N,) (or a bool for one (dof,) configuration): inside the limits and free;
        ``obstacles``: (N, K, 9) layouts, one per row (None: the scene's own obstacles)."""
        arr, batched = self._q(q, "q")
        out = np.empty(len(arr), dtype=bool)
        geo, half, lay = self._tables(obstacles, len(arr))
        _valid_many(arr, self._low, self._high, geo, half, *self._pairs, self._eps, lay, out)
        return out if batched else bool(out[0])

    def segment_valid(self, q0, q1, max_step: float, certified: bool = True, obstacles=None) -> np.ndarray:
        """``Scene.segment_valid``: bool (N,) (or a bool), compiled; ``obstacles`` as in
        :meth:`is_valid`."""
        a, batched = self._q(q0, "q0")
        b, _ = self._q(q1, "q1")
        check_segments(max_step, a.shape, b.shape)
        pairs = self._certified_pairs if certified else self._pairs
        out = np.empty(len(a), dtype=bool)
        geo, half, lay = self._tables(obstacles, len(a))
        _segments(
            a, b, float(max_step), bool(certified), MAX_SWEEP_MARGIN, ROUNDING_MARGIN, self._lever,
            self._low, self._high, geo, half, *pairs, self._eps, lay, STACK_DEPTH, out,
        )  # fmt: skip
        return out if batched else bool(out[0])
