"""The timed planner's race compiled: every attempt of a query in one loop, without Python.

:class:`~mammrl.planners.moving.TimedPolicyPlanner` with ``rollout="compiled"`` hands each
query to :func:`_plan_timed`, a numba kernel that runs the planner's procedure:

1. the mean's rollout in the timed MDP: the actor's MLP (float32, as the torch network computes
   it) on q, the goal and the obstacles where they are at the step's start (poses and
   velocities, :mod:`mammrl.scene.spacetime`'s closed form), the MDP's step (the action on
   the unit ball, q + alpha * a + noise from the attempt's own stream), the move certified free
   in space-time (:func:`~mammrl.scene.spacetime.kernel_moving_segment`), the arm standing
   where it is refused and hit where standing is not free either; on arrival, one timed step
   onto the goal itself;
2. then (with ``lazy``, only where the mean did not arrive) ``attempts - 1`` rollouts with
   ``action_noise`` on the mean's moves, each stopped as soon as it can no longer arrive
   before the best arrival so far: its distance to the goal more than every step left could
   cover (alpha plus that step's own noise, known in advance from the stream). The first to
   arrive wins, the earlier attempt on a tie, as in the TorchRL environment's race, so the
   pruning never changes the answer;
3. the winner retimed (``retime``): waypoints joined and each move at the joints' limits
   wherever that stays free in space-time (the planner's ``_retimed`` rule).

The random draws are the planning stream's (:func:`~mammrl.problem.sampling.keyed_draw`: noise
2 t, action noise 2 t + 1 of attempt a's sub-stream), so a query's plan does not depend on its
batch, and the environment's rollout (``rollout="env"``) draws the same numbers: the two give
the same plans to float32 rounding (``tests/planners/test_moving_compiled.py``). A batch is
split over torch's number of threads.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from mammrl.planners.compiled import CompiledPolicy, _dist32, _mlp, _norm32, goal_features, split_queries
from mammrl.problem.sampling import keyed_draw, row_key
from mammrl.scene.compiled import kernel_own_geometry, kernel_workspace
from mammrl.scene.spacetime import (
    MotionTables,
    kernel_moving_segment,
    kernel_rows_at,
    kernel_velocities_at,
)

__all__ = ["HIT", "NOT_REACHED", "SOLVED", "plan_timed_compiled", "supports"]

#: the status of a query in the kernel's output
SOLVED, NOT_REACHED, HIT = 0, 1, 2


def supports(policy: CompiledPolicy | None) -> bool:
    """Whether the kernel computes this actor: an MLP that reads the moving obstacles."""
    return (
        policy is not None
        and policy.arms[0] == 0
        and policy.layout is not None
        and policy.velocity is not None
    )


def plan_timed_compiled(
    policy: CompiledPolicy,
    checker: Any,
    motion: MotionTables,
    start64: np.ndarray,
    goal64: np.ndarray,
    keys: np.ndarray,
    *,
    alpha: float,
    noise_std: float,
    tolerance: float,
    max_steps: int,
    step_time: float,
    check_step: float,
    attempts: int,
    action_noise: float,
    retime: bool,
    lazy: bool,
    velocity_limits: np.ndarray,
    acceleration_limits: np.ndarray,
) -> tuple[list[np.ndarray | None], list[np.ndarray | None], np.ndarray]:
    """Plan queries (B, dof) from t = 0 in the episodes of ``motion`` (one per query), each from
    its stream ``keys`` (B,): per query the waypoints (exact start and goal at the ends) and
    their times, None without a plan, and the status (SOLVED, NOT_REACHED, HIT)."""
    n, dof = start64.shape
    f32 = np.float32
    index, lc, lr = policy.layout
    v_index, v_scale = policy.velocity
    net = (
        policy.weights, policy.biases, policy.features, policy.centre, policy.radius, policy.alpha,
        f32(policy.clamp), np.ascontiguousarray(index, dtype=np.int64), lc, lr,
        np.ascontiguousarray(v_index, dtype=np.int64), np.ascontiguousarray(v_scale, dtype=np.float32),
    )  # fmt: skip
    tables = checker.kernel_tables()
    low32, high32 = tables[2].astype(np.float32), tables[3].astype(np.float32)
    mdp = (
        f32(alpha), f32(noise_std), f32(tolerance), int(max_steps), float(step_time), f32(step_time),
        float(check_step), int(attempts), f32(action_noise), bool(retime), low32, high32,
        np.ascontiguousarray(velocity_limits, dtype=np.float64),
        np.ascontiguousarray(acceleration_limits, dtype=np.float64), bool(lazy),
    )  # fmt: skip
    out = np.zeros((n, max_steps + 2, dof))
    out_t = np.zeros((n, max_steps + 2))
    length = np.zeros(n, dtype=np.int64)
    status = np.zeros(n, dtype=np.int64)
    args = (
        np.ascontiguousarray(start64.astype(np.float32)), np.ascontiguousarray(goal64.astype(np.float32)),
        np.ascontiguousarray(start64, dtype=np.float64), np.ascontiguousarray(goal64, dtype=np.float64),
        np.ascontiguousarray(keys, dtype=np.uint64), net, mdp, motion.as_tuple(), tables,
        out, out_t, length, status,
    )  # fmt: skip
    split_queries(_plan_timed, n, args)
    paths: list[np.ndarray | None] = [None] * n
    times: list[np.ndarray | None] = [None] * n
    for i in range(n):
        if status[i] == SOLVED:
            paths[i], times[i] = out[i, : length[i]].copy(), out_t[i, : length[i]].copy()
    return paths, times, status


@numba.njit(cache=True, fastmath=False)
def _move_time(q0, q1, vmax, amax):
    """:func:`~mammrl.scene.spacetime.min_move_time` of one move."""
    t = 0.0
    for j in range(q0.shape[0]):
        d = abs(q1[j] - q0[j])
        t = max(t, max(2 * math.sqrt(d / amax[j]), 2 * d / vmax[j]))
    return t


@numba.njit(cache=True, fastmath=False)
def _rollout(
    i, s32, g32, s64, g64, key, sample, best, net, mdp, motion, tables, geo, half, work, ts, pts, sc
):
    """One attempt of query i: returns (k, hit): k > 0 the steps to arrival, ``pts[: k + 2]``
    the waypoints (the start, k states, the goal); 0 if it did not arrive (or was stopped: it
    could not arrive in fewer than ``best`` steps); ``hit``: it ended hit by an obstacle."""
    (weights, biases, features, centre, radius, nalpha, clamp, li, lc, lr, vi, vs) = net
    (alpha, noise_std, tol, max_steps, dt, dt32, check, _, noise, _, low, high, _, _, _) = mdp
    x, hidden, y, q, qh, a, q64, h64, rows, vel, reach = sc
    dof, nf = s32.shape[0], features.shape[0]
    f32 = np.float32
    for j in range(dof):
        q[j] = s32[j]
        pts[0, j] = s64[j]
    if sample and best <= max_steps:  # how far each step can reach: alpha plus its own noise
        for u in range(best):
            e = 0.0
            for j in range(dof):
                v = keyed_draw(key, 2 * u, dof, j)
                e += v * v
            reach[u] = (alpha + noise_std * math.sqrt(e)) * (1 + 1e-5) + 1e-6
    for t in range(max_steps):
        if sample and best <= max_steps:
            left = 0.0
            for u in range(t, best - 1):  # the steps that could still end before the best
                left += reach[u]
            if _dist32(q, g32) - tol > left:
                return 0, False
        t64 = np.float64(f32(t) * dt32)  # the environment's clock (float32 steps times float32 dt)
        kernel_rows_at(motion, i, t64, rows)
        kernel_velocities_at(motion, i, t64, vel)
        goal_features(x, q, g32, features, centre, radius, nalpha)
        m = nf * dof
        for e in range(li.shape[0]):
            x[m + e] = (f32(rows[li[e] // 9, li[e] % 9]) - lc[e]) / lr[e]
        m += li.shape[0]
        for e in range(vi.shape[0]):
            x[m + e] = f32(vel[vi[e] // 3, vi[e] % 3]) / vs[e]
        _mlp(x, weights, biases, hidden, y)
        for j in range(dof):
            a[j] = min(max(f32(math.tanh(y[j])), -clamp), clamp)
        if sample:
            for j in range(dof):
                a[j] = min(max(a[j] + noise * f32(keyed_draw(key, 2 * t + 1, dof, j)), f32(-1.0)), f32(1.0))
        norm = _norm32(a)
        div = norm if norm > f32(1.0) else f32(1.0)
        inside = True
        for j in range(dof):
            qh[j] = q[j] + alpha * (a[j] / div)
            if noise_std > 0:
                qh[j] = qh[j] + noise_std * f32(keyed_draw(key, 2 * t, dof, j))
            inside &= low[j] < qh[j] < high[j]
            q64[j], h64[j] = q[j], qh[j]
        ok = inside and kernel_moving_segment(
            q64, h64, t64, t64 + dt, check, motion, i, tables, geo, half, work, ts
        )
        if not ok:
            if not kernel_moving_segment(
                q64, q64, t64, t64 + dt, check, motion, i, tables, geo, half, work, ts
            ):
                return 0, True  # hit where it stands
        else:
            for j in range(dof):
                q[j] = qh[j]
        for j in range(dof):
            pts[t + 1, j] = q[j]
        if _dist32(q, g32) <= tol:  # arrived: one timed step onto the goal itself
            k = t + 1
            for j in range(dof):
                q64[j] = q[j]
            if kernel_moving_segment(
                q64, g64, k * dt, k * dt + dt, check, motion, i, tables, geo, half, work, ts
            ):
                for j in range(dof):
                    pts[k + 1, j] = g64[j]
                return k, False
            return 0, False
    return 0, False


@numba.njit(cache=True, fastmath=False)
def _retimed(i, path, n, mdp, motion, tables, geo, half, work, ts, out, out_t):
    """The planner's ``_retimed`` of path[:n] (one step every dt): from each kept waypoint the
    farthest later one reachable at the joints' limits and free in space-time. Returns the
    number of waypoints in out, out_t, or 0 where the plan as rolled out stands."""
    check, vmax, amax, dt = mdp[6], mdp[12], mdp[13], mdp[4]
    for j in range(path.shape[1]):
        out[0, j] = path[0, j]
    out_t[0] = 0.0
    cur, m, t = 0, 1, 0.0
    while cur < n - 1:
        found, step = -1, 0.0
        for j in range(n - 1, cur, -1):
            d = max(_move_time(path[cur], path[j], vmax, amax), 1e-3)
            if kernel_moving_segment(
                path[cur], path[j], t, t + d, check, motion, i, tables, geo, half, work, ts
            ):
                found, step = j, d
                break
        if found < 0:
            return 0
        t += step
        out[m] = path[found]
        out_t[m] = t
        m += 1
        cur = found
    if t >= (n - 1) * dt:
        return 0
    return m


@numba.njit(cache=True, nogil=True)
def _plan_timed(
    lo, hi, start, goal, start64, goal64, keys, net, mdp, motion, tables, out, out_t, out_len, status
):
    """The procedure (module docstring) of queries lo .. hi - 1, without the GIL."""
    weights = net[0]
    max_steps, attempts, retime, lazy = mdp[3], mdp[7], mdp[9], mdp[14]
    dof = start.shape[1]
    width = 0
    for layer in range(len(weights)):
        width = max(width, weights[layer].shape[0])
    n_x, n_y = weights[0].shape[1], weights[len(weights) - 1].shape[0]
    k_rows = motion[1].shape[1]
    geo, half = kernel_own_geometry(tables[0], tables[1])
    work = kernel_workspace(geo, dof)
    ts = (np.empty((1, k_rows, 9)), np.empty(dof), np.empty(dof))
    sc = (
        np.zeros(n_x, dtype=np.float32), np.zeros((2, width), dtype=np.float32),
        np.zeros(n_y, dtype=np.float32), np.zeros(dof, dtype=np.float32), np.zeros(dof, dtype=np.float32),
        np.zeros(dof, dtype=np.float32),
        np.zeros(dof), np.zeros(dof), np.zeros((k_rows, 9)), np.zeros((k_rows, 3)), np.zeros(max_steps + 1),
    )  # fmt: skip
    pts = np.zeros((max_steps + 2, dof))
    best_pts = np.zeros((max_steps + 2, dof))
    for i in range(lo, hi):
        best, all_hit = max_steps + 1, True
        for att in range(attempts):
            if lazy and att == 1 and best <= max_steps:
                break  # the mean arrived: no sampled attempts
            k, hit = _rollout(
                i, start[i], goal[i], start64[i], goal64[i], row_key(keys[i], att), att > 0, best,
                net, mdp, motion, tables, geo, half, work, ts, pts, sc,
            )  # fmt: skip
            all_hit &= hit
            if 0 < k < best:
                best = k
                best_pts[: k + 2] = pts[: k + 2]
        if best > max_steps:
            status[i] = HIT if all_hit else NOT_REACHED
            continue
        status[i] = SOLVED
        n = best + 2
        m = (
            _retimed(i, best_pts, n, mdp, motion, tables, geo, half, work, ts, out[i], out_t[i])
            if retime
            else 0
        )
        if m == 0:
            out[i, :n] = best_pts[:n]
            for j in range(n):
                out_t[i, j] = j * mdp[4]
            m = n
        out_len[i] = m
