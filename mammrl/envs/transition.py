"""The MAMMDP's step rule, one definition for the TorchRL environment and the planners' rollout.

Torch only (it imports no TorchRL, and neither does ``mammrl.envs`` until its environment is
used), so that a planner can step the MDP on plain tensors without building an environment.
One step, per row (docs/mdp.md has the paper's constants):

1. :func:`project`: the action onto the unit L2 ball, a <- a / max(1, ||a||);
2. :func:`propose`: q_hat = q + alpha * a + noise_std * noise, the noise standard normal
   (:func:`keyed_noise`: draw 2 t of the row's own stream at step t);
3. :func:`move_valid`: the move is allowed if its ``substeps`` evenly spaced points ending at
   q_hat are inside the limits and collision-free (and, with an exact step, the whole segment
   is certified); :func:`settle`: a refused move leaves the robot at q, and
   :func:`step_length` is what the step adds to the path's length;
4. :func:`goal_reached` and :func:`goal_reward`: reward 0 and terminated when
   ||q - q_goal|| <= eta * alpha, else -1; :func:`truncated` after ``max_steps`` steps.

Among moving obstacles (:mod:`mammrl.scene.motion`) a step also takes time: the fixed
``duration`` of :func:`~mammrl.scene.spacetime.scene_step_duration`, the move timed rest to
rest. :func:`timed_move_valid` checks it in space-time instead of step 3's points: the move
must be free at every instant of the step (certified), and so must standing still when the
move is refused; where neither is, the arm is hit, and the episode ends with
:func:`hit_reward`, the return of never arriving.

:func:`goal_reached` and :func:`goal_reward` are also HER's relabelling and the dm_control
task's: a relabelled transition gets exactly the reward the environment would have given.
"""

from __future__ import annotations

import numpy as np
import torch

from mammrl.problem.sampling import keyed_normal
from mammrl.scene import Scene
from mammrl.scene.spacetime import moving_segments_valid

__all__ = [
    "goal_reached",
    "goal_reward",
    "hit_reward",
    "keyed_noise",
    "move_valid",
    "project",
    "propose",
    "segments_valid",
    "settle",
    "step_length",
    "timed_move_valid",
    "truncated",
]


def project(a: torch.Tensor) -> torch.Tensor:
    """The action projected onto the unit L2 ball over the last dimension: a / max(1, ||a||)."""
    return a / torch.linalg.vector_norm(a, dim=-1, keepdim=True).clamp(min=1.0)


def propose(
    q: torch.Tensor,
    a: torch.Tensor,
    alpha: float,
    noise_std: float = 0.0,
    noise: torch.Tensor | None = None,
    mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """The proposed next configuration q_hat = q + alpha * project(a) + noise_std * noise, with
    ``noise`` standard normal draws of q's shape (needed when ``noise_std`` > 0, ignored at 0).
    ``a`` must already have q's dtype. ``mask`` (bool, q's shape; ``Scene.joint_mask``) keeps
    the other joints still: their action and noise are dropped before the projection."""
    if mask is not None:
        a = a * mask
    q_hat = q + alpha * project(a)
    if noise_std > 0:
        if noise is None:
            raise ValueError(f"propose: noise_std={noise_std} > 0 needs the noise draws, got None")
        q_hat = q_hat + noise_std * (noise if mask is None else noise * mask)
    return q_hat


def keyed_noise(
    keys: np.ndarray,
    t: int | np.ndarray,
    dof: int,
    device: torch.device | str,
    dtype: torch.dtype,
) -> torch.Tensor:
    """Each row's transition noise at its step ``t`` (an int, or one per row): draw 2 t of the
    row's own stream ``keys`` (uint64), whatever the other rows are (draws 2 t + 1 are left to
    the planner's samples)."""
    counters = 2 * t if isinstance(t, int) else 2 * np.asarray(t)
    return torch.from_numpy(keyed_normal(keys, counters, dof)).to(device=device, dtype=dtype)


def move_valid(
    scene: Scene,
    q: torch.Tensor,
    q_hat: torch.Tensor,
    substeps: int,
    exact_step: float | None = None,
    layout: torch.Tensor | None = None,
    points: bool = True,
    compiled: bool = False,
) -> torch.Tensor:
    """bool (N,) on q's device: each move q -> q_hat (finite (N, dof) tensors of the scene's
    dtype) is allowed; a refused one leaves the robot at q.

    - ``substeps``: the move is checked at this many evenly spaced points ending at q_hat
      (q + k / substeps * (q_hat - q), k = 1 .. substeps), each strictly inside the joint
      limits and collision-free;
    - ``exact_step`` (rad): also the whole segment, certified at this spacing
      (``scene.segment_valid``), so that a move clipping an obstacle between two points is
      refused; None: the points alone (the paper's rule);
    - ``points=False`` (only with ``exact_step``): the certified segment alone, without the
      points (a certified segment proves them valid too: the same answer with fewer checks).
      Its end is q_hat; checked after the points it is q + (q_hat - q), the points' last: the
      two differ by a rounding at most, and each caller keeps its own numbers;
    - ``layout``: each row's obstacle layout (N, K, 9), checked, on a scene with randomised
      obstacles; None: the scene's nominal obstacles;
    - ``compiled``: check with the scene's compiled checker (float64, CPU) when it has one, all
      points at once (the planners' rollout); False: the torch kernel in the scene's dtype, the
      cheap tests first (limits at every point, collision at the end point, then the
      intermediate points, each on the rows still allowed: the environment's). Both give the
      answer of checking every point.
    """
    if not points and exact_step is None:
        raise ValueError("move_valid: points=False checks the certified segment alone: give an exact_step")
    if not points:
        return segments_valid(scene, q, q_hat, exact_step, layout, compiled)
    move = q_hat - q
    fractions = torch.arange(1, substeps + 1, dtype=q.dtype, device=q.device) / substeps
    pts = q.unsqueeze(1) + fractions[:, None] * move.unsqueeze(1)  # (N, substeps, dof), last ~ q_hat
    ok = (_points_compiled if compiled else _points_staged)(scene, pts, layout)
    if exact_step is not None and ok.any():
        rows = torch.nonzero(ok).flatten()
        lay = None if layout is None else layout[rows]
        ok[rows] = segments_valid(scene, q[rows], q[rows] + move[rows], exact_step, lay, compiled)
    return ok


def timed_move_valid(
    scene: Scene,
    q: torch.Tensor,
    q_hat: torch.Tensor,
    t: torch.Tensor,
    duration: float,
    phase: torch.Tensor,
    step: float,
    layout: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(ok, hit), bool (N,) each, among moving obstacles: ``ok`` where each move q -> q_hat
    (finite (N, dof)), timed rest to rest over [t, t + duration] (``t`` (N,) s), is inside the
    limits and free at every instant (certified at ``step`` rad; the obstacles' phases
    ``phase`` (N, K), the other rows ``layout``'s); ``hit`` where it is refused and standing
    at q over that interval is not free either."""
    ok = torch.zeros(len(q), dtype=torch.bool, device=q.device)
    inside = ((q_hat > scene.joint_low) & (q_hat < scene.joint_high)).all(-1)
    t0 = t.double().cpu().numpy()
    ph, lay = phase.double().cpu().numpy(), None if layout is None else layout.double().cpu().numpy()

    def free(rows: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        i = rows.cpu().numpy()
        out = moving_segments_valid(
            scene,
            a[rows].double().cpu().numpy(),
            b[rows].double().cpu().numpy(),
            t0[i],
            t0[i] + duration,
            ph[i],
            step,
            None if lay is None else lay[i],
        )
        return torch.from_numpy(out).to(q.device)

    rows = torch.nonzero(inside).flatten()
    if rows.numel():
        ok[rows] = free(rows, q, q_hat)
    hit = torch.zeros_like(ok)
    rows = torch.nonzero(~ok).flatten()
    if rows.numel():
        hit[rows] = ~free(rows, q, q)
    return ok, hit


def hit_reward(steps: torch.Tensor, max_steps: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """The reward of a step that ends with the arm hit (``steps``: the steps taken so far, this
    one included): -1 for it and for each step left, what never arriving would have earned, so
    that no hit pays better than wandering until the time limit."""
    return -(max_steps - steps + 1).clamp(min=1).to(dtype)


def settle(q: torch.Tensor, q_hat: torch.Tensor, ok: torch.Tensor) -> torch.Tensor:
    """The next configuration: q_hat where the move is allowed (``ok``, bool (N,)), else q."""
    return torch.where(ok.unsqueeze(-1), q_hat, q)


def step_length(q: torch.Tensor, q_hat: torch.Tensor, ok: torch.Tensor) -> torch.Tensor:
    """What the step adds to the path's length, (N,): ||q_hat - q|| if allowed, else 0."""
    return torch.where(ok, torch.linalg.vector_norm(q_hat - q, dim=-1), 0.0)


def goal_reached(q: torch.Tensor, goal: torch.Tensor, tolerance: float) -> torch.Tensor:
    """The MDP's goal test: bool (...), ||q - goal|| <= tolerance over the last dimension
    (tolerance = eta * alpha, ``EnvConfig.goal_tolerance``); a point on the boundary counts."""
    return torch.linalg.vector_norm(q - goal, dim=-1) <= tolerance


def goal_reward(reached: torch.Tensor, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """The MDP's sparse reward for the result of :func:`goal_reached`: 0 where reached, else -1."""
    return torch.where(reached, 0.0, -1.0).to(dtype)


def truncated(steps: torch.Tensor, max_steps: int, reached: torch.Tensor) -> torch.Tensor:
    """bool (N,): the episode ends without the goal after ``max_steps`` steps (``steps``: the
    steps taken so far, this one included)."""
    return (steps >= max_steps) & ~reached


def _points_staged(scene: Scene, pts: torch.Tensor, layout: torch.Tensor | None) -> torch.Tensor:
    """Every point of each row (N, K, dof) valid, torch kernel, cheap tests first."""
    n, k, dof = pts.shape
    ok = ((pts > scene.joint_low) & (pts < scene.joint_high)).all(-1).all(-1)
    for cols in ([-1], list(range(k - 1))):
        rows = torch.nonzero(ok).flatten()
        if not cols or rows.numel() == 0:
            continue
        p = pts[rows][:, cols].reshape(-1, dof)
        lay = None if layout is None else layout[rows].repeat_interleave(len(cols), 0)
        # inside the limits by now, and finite: the kernel needs neither check again
        ok[rows] = ~scene.collide_unchecked(p, lay).reshape(rows.numel(), len(cols)).any(-1)
    return ok


def _points_compiled(scene: Scene, pts: torch.Tensor, layout: torch.Tensor | None) -> torch.Tensor:
    """Every point of each row (N, K, dof) valid, all at once (compiled on a CPU)."""
    n, k, dof = pts.shape
    per = None if layout is None else layout.repeat_interleave(k, 0)
    flat = pts.reshape(-1, dof)
    if scene.use_compiled:
        own = None if per is None else per.double().cpu().numpy()
        valid = torch.from_numpy(scene.compiled.is_valid(flat.double().cpu().numpy(), own))
    else:
        valid = scene.is_valid(flat, per)
    return valid.reshape(n, k).all(-1).to(pts.device)


def segments_valid(
    scene: Scene,
    a: torch.Tensor,
    b: torch.Tensor,
    step: float,
    layout: torch.Tensor | None = None,
    compiled: bool = False,
) -> torch.Tensor:
    """bool (N,) on a's device: ``scene.segment_valid`` (certified at ``step``) of each row
    a -> b (finite (N, dof) tensors, in the rows' checked layouts ``layout``, if any); with
    ``compiled`` straight to the scene's compiled checker, when it has one."""
    if compiled and scene.use_compiled:
        own = None if layout is None else layout.double().numpy()
        valid = scene.compiled.segment_valid(a.double().numpy(), b.double().numpy(), step, obstacles=own)
        return torch.from_numpy(valid).to(a.device)
    return scene.segment_valid(a, b, step, obstacles=layout).to(a.device)
