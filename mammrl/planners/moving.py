"""The learned planner among moving obstacles: the policy rolled out in the timed MDP.

A plan is a timed trajectory: waypoint k at ``k * step_time`` seconds, each move between two
waypoints timed rest to rest (:mod:`mammrl.scene.spacetime`) and certified free at every
instant of its interval by the environment's step (:func:`~mammrl.envs.transition.timed_move_valid`).
A rollout that ends within the goal's tolerance takes one more timed step onto the goal
itself, checked the same way. Each query's ``attempts`` rollouts race in one batch: the mean's
and ``attempts - 1`` with ``action_noise`` on the mean's moves; the first to arrive is the
plan (the mean's on a tie), and the batch stops once every query has arrived or failed.
With ``retime`` (the default) the plan is then shortened in time: waypoints joined and each
move at the joints' limits wherever that stays free in space-time (:meth:`_retimed`); the
raw rollout (``retime=False``) is the MDP's trajectory, one step every ``step_time``.

:meth:`TimedPolicyPlanner.act` is the closed loop's half: one action for the world as it is
now, so that an executor re-reads the obstacles every step.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from mammrl.agents.checkpoint import restore_actor
from mammrl.envs import EnvConfig, MAMEnv
from mammrl.envs.mammdp import TIMED_CHECK_STEP
from mammrl.planners.compiled import CompiledPolicy, compile_policy
from mammrl.planners.moving_compiled import HIT, plan_timed_compiled, supports
from mammrl.planners.policy import _PlainPolicy
from mammrl.planners.result import TimedPlanResult, path_costs
from mammrl.problem.queries import check_queries
from mammrl.problem.sampling import keyed_normal, query_keys, row_keys
from mammrl.scene import Scene
from mammrl.scene.scene import NUMPY_DTYPES
from mammrl.scene.spacetime import min_move_time, motion_tables, moving_segments_valid, scene_step_duration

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
        retime: bool = True,
        rollout: str = "compiled",
        lazy_attempts: bool = True,
        **_: Any,
    ):
        if not scene.has_motion:
            raise ValueError(f"scene {scene.name!r} has no moving obstacle: plan it with PolicyPlanner")
        if not (isinstance(attempts, int) and attempts >= 1):
            raise ValueError(f"attempts must be an integer >= 1, got {attempts!r}")
        self.actor, self.scene, self.env_config = actor, scene, env_config
        self.attempts, self.seed = attempts, seed
        self.action_noise = 0.5 if action_noise is None else float(action_noise)
        self.step = env_config.exact_check_step or TIMED_CHECK_STEP
        self.retime = bool(retime)
        if rollout not in ("compiled", "env"):
            raise ValueError(f"rollout must be 'compiled' or 'env', got {rollout!r}")
        self.rollout = rollout
        self.lazy_attempts = bool(lazy_attempts)
        self._kernel_policy: CompiledPolicy | None | bool = False  # built on first use
        self._envs: dict[int, tuple[MAMEnv, torch.Tensor]] = {}  # by batch size: env, its fresh noise state

    @classmethod
    def from_run(
        cls, path: str | Path, device: str | torch.device = "cpu", **kwargs: Any
    ) -> TimedPolicyPlanner:
        """The actor of a training run on a moving scene (its directory or a checkpoint), with the
        run's ``eval`` settings as the procedure; keyword arguments override."""
        actor, scene, env_config, options = restore_actor(path, device)
        return cls(actor, scene, env_config, **{**options, **kwargs})

    @property
    def step_time(self) -> float:
        """Seconds per step of the timed MDP the plans are made in (the env's own rule)."""
        return scene_step_duration(self.scene, self.env_config.alpha, self.env_config.noise_std)

    def _env(self, n: int) -> MAMEnv:
        """The timed MDP for ``n`` rows, built once (a few ms) and its noise stream restarted,
        so that a call's answers do not depend on the calls before it."""
        if n not in self._envs:
            env = MAMEnv(self.scene, n, self.env_config, self.seed)
            self._envs = {n: (env, env._generator.get_state())}
        env, fresh = self._envs[n]
        env._generator.set_state(fresh)
        return env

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
        n, space = len(s), self.scene.layouts
        # the environment keeps phases and layouts in the scene's dtype: every check here takes
        # the same numbers
        ph = _rounded(space.phases(phase, n), self.scene.dtype)
        given = None if obstacles is None else space.check(obstacles, allow_outside, "plan: obstacles", n)[0]
        base = _rounded(
            np.broadcast_to(space.nominal if given is None else given.numpy(), (n, *space.shape)),
            self.scene.dtype,
        )
        keys = query_keys(self.seed, s.numpy(), g.numpy(), np.concatenate([base.reshape(n, -1), ph], 1))
        kernel = self._kernel()
        if kernel is not None:
            motion = motion_tables(self.scene, ph, base, n)
            now = motion.at(0.0)
            s64, g64 = s.numpy(), g.numpy()
            apart = np.linalg.norm(s64 - g64, axis=-1) > self.env_config.goal_tolerance
            ends = _rounded(np.concatenate([s64, g64]), self.scene.dtype)  # checked as is_valid checks
            free = (
                np.isfinite(ends).all()
                and self.scene.compiled.is_valid(ends, np.concatenate([now, now])).all()
            )
            if not (apart.all() and free):  # the errors' messages
                check_queries(self.scene, s, g, self.env_config.goal_tolerance, "plan", torch.as_tensor(now))
            cfg = self.env_config
            paths, times, status = plan_timed_compiled(
                kernel, self.scene.compiled, motion, s64, g64, keys, alpha=cfg.alpha,
                noise_std=cfg.noise_std, tolerance=cfg.goal_tolerance, max_steps=cfg.max_steps,
                step_time=self.step_time, check_step=self.step, attempts=self.attempts,
                action_noise=self.action_noise, retime=self.retime, lazy=self.lazy_attempts,
                velocity_limits=self.scene.velocity_limits.cpu().double().numpy(),
                acceleration_limits=self.scene.acceleration_limits.cpu().double().numpy(),
            )  # fmt: skip
            hit = status == HIT
        else:
            paths, times, hit = self._plan_env(s, g, ph, None if given is None else base, allow_outside, keys)
        success = np.array([p is not None for p in paths])
        hit = np.asarray(hit) & ~success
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

    def _kernel(self) -> CompiledPolicy | None:
        """The actor's arrays for the compiled race, or None where it does not apply: the env
        rollout chosen, a scene without the compiled checker, an actor the kernel does not compute."""
        if self.rollout != "compiled" or not self.scene.use_compiled:
            return None
        if self._kernel_policy is False:
            policy = (
                compile_policy(_PlainPolicy(self.actor))
                if isinstance(self.actor, TensorDictModuleBase)
                else None
            )
            self._kernel_policy = policy if supports(policy) else None
        return self._kernel_policy

    def _plan_env(self, s, g, ph, lay, allow_outside, keys):
        """The race in the TorchRL environment (``rollout="env"``, the kernel's oracle): the
        attempts of every query in one batch, attempt-major (with ``lazy_attempts``, the mean's
        first, then the sampled ones of the queries it did not solve); the paths, times and hits."""
        n = len(s)
        paths: list[np.ndarray | None] = [None] * n
        times: list[np.ndarray | None] = [None] * n
        hit = np.ones(n, dtype=bool)
        every = list(range(self.attempts))
        todo = np.arange(n)
        for ids in [every[:1], every[1:]] if self.lazy_attempts else [every]:
            m, reps = len(todo), len(ids)
            if not (m and reps):
                continue
            attempt = np.repeat(ids, m)
            noise = torch.from_numpy(np.where(attempt == 0, 0.0, self.action_noise)).float()[:, None]
            got, was_hit = self._rollout(
                s[todo].repeat(reps, 1),
                g[todo].repeat(reps, 1),
                np.tile(ph[todo], (reps, 1)),
                None if lay is None else np.tile(lay[todo], (reps, 1, 1)),
                allow_outside,
                noise,
                row_keys(np.tile(keys[todo], reps), attempt),
                np.tile(np.arange(m), reps),
            )
            hit[todo] &= was_hit.reshape(reps, m).all(0)
            for j, i in enumerate(todo):  # the rollout that arrived first; the earlier attempt on a tie
                arrived = [got[r * m + j] for r in range(reps) if got[r * m + j] is not None]
                if arrived:
                    paths[i], times[i] = min(arrived, key=lambda pt: pt[1][-1])
            todo = np.array([i for i in todo if paths[i] is None], dtype=int)
        if self.retime:
            for i in range(n):
                if paths[i] is not None:
                    own = self.scene.layouts.nominal if lay is None else lay[i]
                    paths[i], times[i] = self._retimed(
                        paths[i], times[i], ph[i], _rounded(own, self.scene.dtype)
                    )
        return paths, times, hit

    def _retimed(self, path: np.ndarray, times: np.ndarray, phase: np.ndarray, layout: Any):
        """The plan with its waypoints joined and each move at its shortest rest-to-rest time
        (:func:`~mammrl.scene.spacetime.min_move_time`), where that stays free in space-time:
        from each kept waypoint the farthest later one reachable so, every candidate checked in
        one call. Where no candidate is free at its new time, the plan as rolled out."""
        episode = self.scene.layouts.episode(phase, layout)
        q, t, i, last = [path[0]], [0.0], 0, len(path) - 1
        while i < last:
            later = np.arange(i + 1, last + 1)
            dt = np.maximum(min_move_time(self.scene, path[i], path[later]), 1e-3)
            free = moving_segments_valid(
                self.scene, np.repeat(path[i : i + 1], len(later), 0), path[later], t[-1], t[-1] + dt,
                max_step=self.step, episode=episode,
            )  # fmt: skip
            if not free.any():
                return path, times
            j = int(np.flatnonzero(free)[-1])
            i = int(later[j])
            q.append(path[i])
            t.append(t[-1] + float(dt[j]))
        if t[-1] >= times[-1]:
            return path, times
        return np.stack(q), np.array(t)

    def _rollout(self, s, g, phase, lay, allow_outside, noise, keys, query):
        """One rollout per row, rows of the same ``query`` (R,) racing, each from its stream
        ``keys`` (noise: draw 2 t; action noise: 2 t + 1): a row within the goal's tolerance
        takes one timed step onto the goal, and its query is done once that step is free; the
        batch stops once every query is done or has every row ended. Per row the timed path
        (waypoints, times) or None, and whether it ended with the arm hit."""
        n, dof = s.shape
        env = self._env(n)
        td = env.reset_to(s, g, obstacles=lay, allow_outside=allow_outside, phase=phase, noise_keys=keys)
        step_time = env.step_time
        traj = [s.numpy()]
        ended = np.full(n, -1)
        hit = np.zeros(n, dtype=bool)
        result: list[tuple[np.ndarray, np.ndarray] | None] = [None] * n
        queries = int(query.max()) + 1
        solved = np.zeros(queries, dtype=bool)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            for t in range(self.env_config.max_steps):
                td = self.actor(td)
                if bool((noise > 0).any()):
                    eps = torch.from_numpy(keyed_normal(keys, 2 * t + 1, dof)).to(torch.float32)
                    td["action"] = (td["action"] + noise * eps).clamp(-1.0, 1.0)
                out = env.step(td)["next"]
                traj.append(out["observation"].double().numpy())
                new = (ended < 0) & out["done"].reshape(-1).numpy()
                ended[new] = t + 1
                hit |= new & out["collided"].reshape(-1).numpy()
                rows = np.flatnonzero(new & out["success"].reshape(-1).numpy())
                if len(rows):  # the step onto the goal itself, timed and checked like any other
                    last, t_last = traj[-1][rows], (t + 1) * step_time
                    ok = moving_segments_valid(
                        self.scene, last, g[rows].numpy(), t_last, t_last + step_time, phase[rows], self.step,
                        None if lay is None else lay[rows],
                    )  # fmt: skip
                    for i in rows[ok]:
                        p = np.concatenate([np.stack([x[i] for x in traj]), g[i : i + 1].numpy()])
                        result[i] = (p, np.arange(len(p)) * step_time)
                        solved[query[i]] = True
                over = np.bincount(query[ended >= 0], minlength=queries) == np.bincount(
                    query, minlength=queries
                )
                if (over | solved).all():
                    break
                td = out
        return result, hit


def _rounded(x: Any, dtype: torch.dtype) -> np.ndarray:
    """float64 copies of ``x``'s numbers rounded to ``dtype``, as the environment stores them."""
    return np.asarray(x, dtype=np.float64).astype(NUMPY_DTYPES.get(dtype, np.float64)).astype(np.float64)
