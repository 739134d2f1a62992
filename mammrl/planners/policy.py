"""The learned planner: roll out a trained actor's deterministic action (the paper's Fig. 9).

From (q_init, q_goal) the actor outputs its mean action, the environment applies it (with
its noise: the measurement is the next state) and the loop repeats until the goal test
holds (||q - q_goal|| <= eta * alpha) or T steps pass. The exact goal is appended, and
every segment of the path, appended one included, is validated at ``validate_step``
spacing with ``scene.segment_valid``: a path that fails is a failure, never a success.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from mammrl.envs import EnvConfig, MAMEnv, check_queries
from mammrl.planners.result import PlanResult, path_cost, validate_paths
from mammrl.scene import Scene
from mammrl.validation import as_batch

__all__ = ["PolicyPlanner"]


class PolicyPlanner:
    def __init__(
        self,
        actor: TensorDictModuleBase,
        scene: Scene,
        env_config: EnvConfig,
        validate_step: float = 0.01,
        seed: int = 0,
    ):
        self.actor, self.scene, self.env_config = actor, scene, env_config
        self.validate_step, self.seed = float(validate_step), seed
        self._envs: dict[int, MAMEnv] = {}

    @classmethod
    def from_run(cls, path: str | Path, device: str | torch.device = "cpu", **kwargs: Any) -> PolicyPlanner:
        """Load the actor of a training run (its directory) or of a checkpoint file."""
        from mammrl.training.restore import restore_actor

        actor, scene, env_config = restore_actor(path, device)
        return cls(actor, scene, env_config, **kwargs)

    def _env(self, n: int) -> MAMEnv:
        if n not in self._envs:
            self._envs = {n: MAMEnv(self.scene, n, self.env_config, self.seed)}
        return self._envs[n]

    @torch.no_grad()
    def plan(self, start: Any, goal: Any) -> PlanResult:
        """Plan B queries at once: start and goal (B, dof) or (dof,), tensors or arrays.

        Raises ``ValueError`` for a start or goal outside the limits or in collision.
        A goal within eta * alpha of its start is solved by the straight segment.
        """
        t0 = time.perf_counter()
        s, g = check_queries(self.scene, start, goal, 0.0, source="plan")
        # the path's end points are exactly the caller's start and goal, in float64
        s64 = as_batch(start, self.scene.dof, name="start", dtype=torch.float64)[0].numpy()
        g64 = as_batch(goal, self.scene.dof, name="goal", dtype=torch.float64)[0].numpy()
        b, tol = s.shape[0], self.env_config.goal_tolerance
        trivial = (torch.linalg.vector_norm(s - g, dim=-1) <= tol).cpu().numpy()
        reached = trivial.copy()
        steps = np.zeros(b, dtype=int)
        todo = np.nonzero(~trivial)[0]
        if len(todo):
            env = self._env(len(todo))
            td = env.reset_to(s[todo], g[todo])
            sub_done = np.zeros(len(todo), dtype=bool)
            sub_traj = [s[todo].cpu().double().numpy()]
            with set_exploration_type(ExplorationType.DETERMINISTIC):
                for _ in range(self.env_config.max_steps):
                    td = self.actor(td)
                    out = env.step(td)["next"]
                    q = out["observation"].cpu().double().numpy()
                    hit = out["terminated"].reshape(-1).cpu().numpy() & ~sub_done
                    reached[todo[hit]] = True
                    steps[todo[~sub_done]] += 1
                    sub_done |= hit
                    sub_traj.append(np.where(sub_done[:, None] & ~hit[:, None], sub_traj[-1], q))
                    if sub_done.all():
                        break
                    td = out.select("observation", "achieved_goal", "desired_goal")
            traj_arr = np.stack(sub_traj, 1)  # (n, L, dof)
        paths: list[np.ndarray | None] = [None] * b
        reason = ["" for _ in range(b)]
        for i in range(b):
            if trivial[i]:
                paths[i] = np.stack([s64[i], g64[i]])
            elif reached[i]:
                j = int(np.nonzero(todo == i)[0][0])
                pts = traj_arr[j, : steps[i] + 1].copy()
                pts[0] = s64[i]
                keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 0])
                paths[i] = np.concatenate([pts[keep], g64[i][None]])
            else:
                reason[i] = f"goal not reached in {self.env_config.max_steps} steps"
        valid = validate_paths(self.scene, paths, self.validate_step)
        for i in range(b):
            if paths[i] is not None and not valid[i]:
                paths[i], reason[i] = None, f"path failed validation at spacing {self.validate_step} rad"
        success = np.array([p is not None for p in paths])
        cost = np.array([path_cost(p) if p is not None else np.inf for p in paths])
        return PlanResult(success, paths, cost, time.perf_counter() - t0, reason)
