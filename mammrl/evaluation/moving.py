"""Executing plans among moving obstacles: open loop (a timed plan played as planned) and closed
loop (the policy re-reading the world every step).

:func:`execute_plans` plays timed plans (:class:`~mammrl.planners.result.TimedPlanResult`)
among the obstacles as they really move (phases that may differ from those planned for): a
plan meets an obstacle unless every move is free at every instant (the certified space-time
check, :func:`~mammrl.planners.spacetime.timed_path_valid`).

:func:`closed_loop` is the executor of a policy: the world is the timed MDP
(:class:`~mammrl.envs.MAMEnv`) with the real phases, and every step the policy sees only what a
sensor gives, the configuration, the goal and the obstacles' current poses and velocities
(:meth:`~mammrl.planners.moving.TimedPolicyPlanner.act`). The executor holds the arm where a
commanded move is not free during its step (the MDP's rule); an obstacle that reaches a
holding arm is a contact. An execution succeeds when it comes within the goal tolerance
without contact and its last move onto the goal is free.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from mammrl.envs import MAMEnv
from mammrl.planners.moving import TimedPolicyPlanner
from mammrl.planners.result import TimedPlanResult
from mammrl.planners.spacetime import timed_path_valid
from mammrl.scene.spacetime import moving_segments_valid

__all__ = ["ClosedLoop", "closed_loop", "execute_plans"]


def execute_plans(
    scene: Any, result: TimedPlanResult, phase: Any, obstacles: Any = None, step: float = 0.01
) -> np.ndarray:
    """bool (B,): the plan of query i, played as timed among the obstacles at phases
    ``phase[i]`` (the other rows ``obstacles[i]``), meets an obstacle. False for a failure (no
    plan is played)."""
    ph = np.asarray(phase, dtype=np.float64)
    lay = None if obstacles is None else np.asarray(obstacles, dtype=np.float64)
    contact = np.zeros(len(result.success), dtype=bool)
    for i in np.flatnonzero(result.success):
        own = None if lay is None else lay[i]
        contact[i] = not timed_path_valid(scene, result.paths[i], result.times[i], ph[i], step, own)
    return contact


@dataclass
class ClosedLoop:
    """Per query: ``reached`` the goal without contact, ``contact`` with an obstacle, and
    ``duration`` (s, inf where not reached); ``time_s`` the wall time of the executions."""

    reached: np.ndarray
    contact: np.ndarray
    duration: np.ndarray
    time_s: float


def closed_loop(
    planner: TimedPolicyPlanner,
    start: Any,
    goal: Any,
    phase: Any,
    obstacles: Any = None,
    replan: bool = False,
) -> ClosedLoop:
    """Execute every query (start, goal (B, dof)) with the policy acting on the world as it is
    at each step, the obstacles at phases ``phase`` (B, K) (module docstring). ``replan``: each
    step the planner plans afresh from the configuration and the world as sensed (the phases
    that put the obstacles where they are now, ``LayoutSpace.sensed_phases``), and the
    executor commands the plan's first step (the policy's own action where no plan is found)."""
    t0 = time.perf_counter()
    s = torch.as_tensor(start, dtype=torch.float64)
    g = torch.as_tensor(goal, dtype=torch.float64)
    n = len(s)
    space = planner.scene.layouts
    ph = np.broadcast_to(np.asarray(phase, dtype=np.float64), (n, space.shape[0]))
    lay = None if obstacles is None else np.broadcast_to(np.asarray(obstacles), (n, *space.shape))
    env = MAMEnv(planner.scene, n, planner.env_config, planner.seed)
    td = env.reset_to(s, g, obstacles=obstacles, phase=ph)
    fresh = TimedPolicyPlanner(
        planner.actor, planner.scene, planner.env_config, planner.attempts, planner.action_noise,
        planner.seed, retime=False,
    )  # fmt: skip
    ended = np.full(n, -1)
    reached = np.zeros(n, dtype=bool)
    contact = np.zeros(n, dtype=bool)
    last = s.numpy().copy()
    for k in range(planner.env_config.max_steps):
        td["action"] = planner.act(
            td["observation"], td["desired_goal"], td["obstacles"], td["obstacle_velocity"]
        )
        if replan:
            _replanned(fresh, td, g, lay, np.flatnonzero(ended < 0))
        out = env.step(td)["next"]
        new = (ended < 0) & out["done"].reshape(-1).numpy()
        ended[new] = k + 1
        reached |= new & out["success"].reshape(-1).numpy()
        contact |= new & out["collided"].reshape(-1).numpy()
        last[new] = out["observation"][torch.as_tensor(new)].double().numpy()
        if (ended >= 0).all():
            break
        td = out
    rows = np.flatnonzero(reached)
    step_time = env.step_time
    if len(rows):  # the last move onto the goal itself
        t_last = ended[rows] * step_time
        free = moving_segments_valid(
            planner.scene, last[rows], g[rows].numpy(), t_last, t_last + step_time, ph[rows], planner.step,
            None if lay is None else lay[rows],
        )  # fmt: skip
        reached[rows[~free]] = False
    duration = np.where(reached, (ended + 1) * step_time, np.inf)
    return ClosedLoop(reached, contact, duration, time.perf_counter() - t0)


def _replanned(planner: TimedPolicyPlanner, td: Any, goal: torch.Tensor, lay: Any, live: np.ndarray) -> None:
    """Replace the actions of rows ``live`` by the first step of a fresh plan from where each
    row is, in the world it senses."""
    sensed = planner.scene.layouts.sensed_phases(
        td["obstacles"][live].double().numpy(), td["obstacle_velocity"][live].double().numpy()
    )
    q = td["observation"][live].double()
    plan = planner.plan(q, goal[live], None if lay is None else lay[live], phase=sensed)
    for j, i in enumerate(live):
        if plan.success[j]:
            step = (torch.as_tensor(plan.paths[j][1]) - q[j]) / planner.env_config.alpha
            td["action"][i] = (step / step.norm().clamp(min=1.0)).to(td["action"].dtype)
