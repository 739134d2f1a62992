"""The learned planner among moving obstacles: the policy rolled out in the timed MDP.

A plan is a timed trajectory: waypoint k at ``k * step_time`` seconds, each move between two
waypoints timed rest to rest (:mod:`mammrl.scene.spacetime`) and certified free at every
instant of its interval by the environment's step (:func:`~mammrl.envs.transition.timed_move_valid`).
A rollout that ends within the goal's tolerance takes one more timed step onto the goal
itself, checked the same way. The mean's rollout goes first; queries it fails are tried again
with ``action_noise`` on the mean's moves, up to ``attempts`` rollouts in all.

:meth:`TimedPolicyPlanner.act` is the closed loop's half: one action for the world as it is
now, so that an executor re-reads the obstacles every step.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from mammrl.envs import EnvConfig, MAMEnv
from mammrl.envs.mammdp import TIMED_CHECK_STEP
from mammrl.planners.result import TimedPlanResult, path_costs
from mammrl.scene import Scene
from mammrl.scene.spacetime import moving_segments_valid

__all__ = ["TimedPolicyPlanner"]


class TimedPolicyPlanner:
    """Plans queries (start, goal, the obstacles' phases) with a policy of the timed MDP."""

    def __init__(
        self,
        actor: Any,
        scene: Scene,
        env_config: EnvConfig,
        attempts: int = 4,
        action_noise: float | None = 0.5,
        seed: int = 0,
        **_: Any,
    ):
        if scene.layouts is None or not scene.layouts.moving:
            raise ValueError(f"scene {scene.name!r} has no moving obstacle: plan it with PolicyPlanner")
        if not (isinstance(attempts, int) and attempts >= 1):
            raise ValueError(f"attempts must be an integer >= 1, got {attempts!r}")
        self.actor, self.scene, self.env_config = actor, scene, env_config
        self.attempts, self.seed = attempts, seed
        self.action_noise = 0.5 if action_noise is None else float(action_noise)
        self.step = env_config.exact_check_step or TIMED_CHECK_STEP

    @property
    def step_time(self) -> float:
        return MAMEnv(self.scene, 1, self.env_config).step_time

    def act(self, q: Any, goal: Any, obstacles_now: Any, velocity_now: Any) -> torch.Tensor:
        """(B, dof) the mean action for configurations ``q`` toward ``goal`` (B, dof) with the
        obstacles where they are now, ``obstacles_now`` (B, K, 9), moving at ``velocity_now``
        (B, K, 3) m/s: the executor's step ``q + alpha * action`` is the MDP's."""
        dt = self.scene.dtype
        td = TensorDict(
            {
                "observation": torch.as_tensor(q, dtype=dt),
                "desired_goal": torch.as_tensor(goal, dtype=dt),
                "obstacles": torch.as_tensor(obstacles_now, dtype=dt),
                "obstacle_velocity": torch.as_tensor(velocity_now, dtype=dt),
            },
            batch_size=[len(q)],
        )
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            return self.actor(td)["action"]

    def plan(
        self, start: Any, goal: Any, obstacles: Any = None, allow_outside: bool = False, phase: Any = None
    ) -> TimedPlanResult:
        """Plan every query from t = 0: ``phase`` (K,) or (B, K) the moving obstacles' phases
        (None: each range's low end), ``obstacles`` the other rows' layout as for any planner."""
        t0 = time.perf_counter()
        s = torch.as_tensor(start, dtype=torch.float64).reshape(-1, self.scene.dof)
        g = torch.as_tensor(goal, dtype=torch.float64).reshape(-1, self.scene.dof)
        n, k = len(s), self.scene.layouts.shape[0]
        ph = np.broadcast_to(np.asarray(self.scene.layouts.phase_low if phase is None else phase), (n, k))
        lay = None if obstacles is None else np.broadcast_to(np.asarray(obstacles), (n, k, 9))
        paths: list[np.ndarray | None] = [None] * n
        times: list[np.ndarray | None] = [None] * n
        hit = np.ones(n, dtype=bool)
        gen = torch.Generator().manual_seed(self.seed)
        for attempt in range(self.attempts):
            rows = [i for i in range(n) if paths[i] is None]
            if not rows:
                break
            got, was_hit = self._rollout(
                s[rows],
                g[rows],
                ph[rows],
                None if lay is None else lay[rows],
                allow_outside,
                0.0 if attempt == 0 else self.action_noise,
                gen,
            )
            for j, i in enumerate(rows):
                hit[i] &= was_hit[j]
                if got[j] is not None:
                    paths[i], times[i] = got[j]
        success = np.array([p is not None for p in paths])
        hit &= ~success
        reason = [
            "" if ok else ("hit by a moving obstacle" if h else "no rollout reached the goal")
            for ok, h in zip(success, hit, strict=True)
        ]
        return TimedPlanResult(
            success,
            paths,
            path_costs(paths),
            time.perf_counter() - t0,
            reason,
            planner=["learned" if ok else "" for ok in success],
            times=times,
            collided=hit,
        )

    def _rollout(self, s, g, phase, lay, allow_outside, noise, gen):
        """One rollout per row: per row the timed path (waypoints, times) or None, and whether it
        ended with the arm hit."""
        n = len(s)
        env = MAMEnv(self.scene, n, self.env_config, self.seed)
        td = env.reset_to(s, g, obstacles=lay, allow_outside=allow_outside, phase=phase)
        traj = [s.numpy()]
        ended = np.full(n, -1)
        reached = np.zeros(n, dtype=bool)
        hit = np.zeros(n, dtype=bool)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            for t in range(self.env_config.max_steps):
                td = self.actor(td)
                if noise > 0:
                    eps = torch.randn(td["action"].shape, generator=gen, dtype=td["action"].dtype)
                    td["action"] = (td["action"] + noise * eps).clamp(-1.0, 1.0)
                out = env.step(td)["next"]
                traj.append(out["observation"].double().numpy())
                new = (ended < 0) & out["done"].reshape(-1).numpy()
                ended[new] = t + 1
                reached |= new & out["success"].reshape(-1).numpy()
                hit |= new & out["collided"].reshape(-1).numpy()
                if (ended >= 0).all():
                    break
                td = out
        step_time = env.step_time
        path = np.stack(traj, axis=1)  # (n, T + 1, dof)
        rows = np.flatnonzero(reached)
        result: list[tuple[np.ndarray, np.ndarray] | None] = [None] * n
        if len(rows):  # the last step onto the goal itself, timed and checked like any other
            last = path[rows, ended[rows]]
            t_last = ended[rows] * step_time
            ok = moving_segments_valid(
                self.scene,
                last,
                g[rows].numpy(),
                t_last,
                t_last + step_time,
                phase[rows],
                self.step,
                None if lay is None else lay[rows],
            )
            for j, i in enumerate(rows):
                if ok[j]:
                    p = np.concatenate([path[i, : ended[i] + 1], g[i : i + 1].numpy()])
                    result[i] = (p, np.arange(len(p)) * step_time)
        return result, hit
