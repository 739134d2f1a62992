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
    """Plans with a trained actor. ``attempts=1`` (the default) is the paper's procedure: one
    deterministic rollout. With ``attempts=k`` it also rolls out k - 1 samples of the
    stochastic policy for every query and keeps the shortest path that passes validation.
    ``shortcut=True`` then shortens the chosen path greedily (the reference planner's
    shortcutting; the result is validated like any path).
    """

    def __init__(
        self,
        actor: TensorDictModuleBase,
        scene: Scene,
        env_config: EnvConfig,
        validate_step: float = 0.01,
        seed: int = 0,
        attempts: int = 1,
        shortcut: bool = False,
    ):
        if not (isinstance(attempts, int) and attempts >= 1):
            raise ValueError(f"attempts must be an integer >= 1, got {attempts!r}")
        self.actor, self.scene, self.env_config = actor, scene, env_config
        self.validate_step, self.seed, self.attempts = float(validate_step), seed, attempts
        self.shortcut = bool(shortcut)
        self._envs: dict[int, MAMEnv] = {}

    @classmethod
    def from_run(cls, path: str | Path, device: str | torch.device = "cpu", **kwargs: Any) -> PolicyPlanner:
        """Load the actor of a training run (its directory) or of a checkpoint file. The run's
        ``eval.attempts`` is the default number of attempts; keyword arguments override."""
        from mammrl.training.restore import restore_actor

        actor, scene, env_config, options = restore_actor(path, device)
        return cls(actor, scene, env_config, **{**options, **kwargs})

    def _env(self, n: int) -> MAMEnv:
        if n not in self._envs:
            self._envs = {n: MAMEnv(self.scene, n, self.env_config, self.seed)}
        return self._envs[n]

    def _rollout(
        self, s: torch.Tensor, g: torch.Tensor, exploration: ExplorationType
    ) -> list[np.ndarray | None]:
        """Roll out from s to g (n, dof); the waypoints up to the goal test, None if not reached."""
        n = s.shape[0]
        env = self._env(n)
        td = env.reset_to(s, g)
        done = np.zeros(n, dtype=bool)
        steps = np.zeros(n, dtype=int)
        traj = [s.cpu().double().numpy()]
        with set_exploration_type(exploration):
            for _ in range(self.env_config.max_steps):
                td = self.actor(td)
                out = env.step(td)["next"]
                hit = out["terminated"].reshape(-1).cpu().numpy() & ~done
                steps[~done] += 1
                done |= hit
                q = out["observation"].cpu().double().numpy()
                traj.append(np.where((done & ~hit)[:, None], traj[-1], q))
                if done.all():
                    break
                td = out.select("observation", "achieved_goal", "desired_goal")
        arr = np.stack(traj, 1)  # (n, L, dof)
        return [arr[i, : steps[i] + 1] if done[i] else None for i in range(n)]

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
        b, k = s.shape[0], self.attempts
        trivial = (torch.linalg.vector_norm(s - g, dim=-1) <= self.env_config.goal_tolerance).cpu().numpy()
        todo = np.nonzero(~trivial)[0]
        candidates: list[list[np.ndarray]] = [[] for _ in range(b)]  # per query, the paths to validate
        for i in np.nonzero(trivial)[0]:
            candidates[i].append(np.stack([s64[i], g64[i]]))
        if len(todo):
            idx = torch.as_tensor(todo, device=s.device)
            rollouts = self._rollout(s[idx], g[idx], ExplorationType.DETERMINISTIC)
            if k > 1:
                rep = idx.repeat(k - 1)
                rollouts += self._rollout(s[rep], g[rep], ExplorationType.RANDOM)
            for j, pts in enumerate(rollouts):
                i = int(todo[j % len(todo)])
                if pts is not None:
                    pts = pts.copy()
                    pts[0] = s64[i]
                    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 0])
                    candidates[i].append(np.concatenate([pts[keep], g64[i][None]]))
        flat = [p for c in candidates for p in c]
        valid = iter(validate_paths(self.scene, flat, self.validate_step)) if flat else iter(())
        paths: list[np.ndarray | None] = [None] * b
        reason = ["" for _ in range(b)]
        for i, cands in enumerate(candidates):
            ok = [p for p in cands if next(valid)]
            if ok:
                paths[i] = min(ok, key=path_cost)
                if self.shortcut:
                    from mammrl.planners.reference import shortcut

                    short = shortcut(self.scene, paths[i], self.validate_step)
                    paths[i] = (
                        short if validate_paths(self.scene, [short], self.validate_step)[0] else paths[i]
                    )
            elif cands:
                reason[i] = f"path failed validation at spacing {self.validate_step} rad"
            else:
                reason[i] = f"goal not reached in {self.env_config.max_steps} steps"
        success = np.array([p is not None for p in paths])
        cost = np.array([path_cost(p) if p is not None else np.inf for p in paths])
        return PlanResult(success, paths, cost, time.perf_counter() - t0, reason)
