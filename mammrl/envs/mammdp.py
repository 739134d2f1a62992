"""The multi-arm manipulator MDP (MAMMDP) as a batched TorchRL environment.

N independent episodes are stepped in one set of tensor operations with the scene's torch
checker. One step, per episode (docs/scene.md has the paper's constants):

1. project the action onto the unit L2 ball: a <- a / max(1, ||a||);
2. q_hat = q + alpha * a + N(0, noise_std^2 I);
3. check the move at ``substeps`` evenly spaced points ending at q_hat (limits and
   collision); optionally also the whole segment at ``exact_check_step`` spacing;
4. if any check fails the arm stays at q (``blocked``), else q <- q_hat;
5. reward 0 and ``terminated`` when ||q - q_goal|| <= eta * alpha, else -1;
   ``truncated`` after ``max_steps`` steps without reaching the goal.

The rule itself is :mod:`mammrl.envs.transition`, the one definition that the planners'
plain-tensor rollout steps too; this environment is its reference. Step 5 is
:func:`goal_reached` and :func:`goal_reward` (re-exported here): HER's relabelling and the
dm_control task use them too, so that a relabelled transition gets exactly the reward the
environment would have given.

Each step also reports ``success`` (the goal test) and ``path_length`` (the geometric
length of the path executed so far in this episode), so that a finished episode's entry
carries its success and its path length.

On a scene with randomised obstacles (:mod:`mammrl.scene.layouts`) every episode also draws
a layout at reset, its obstacles are checked in step 3, and the observation carries it as
``obstacles`` (N, K, 9): a policy conditioned on it plans in layouts it never saw.

On a scene with moving obstacles (:mod:`mammrl.scene.motion`) the MDP has time: each episode
draws its obstacles' phases at reset (``phase`` (N, K)), every step lasts ``step_time``
seconds (:func:`~mammrl.scene.spacetime.scene_step_duration`), step 3 is
:func:`~mammrl.envs.transition.timed_move_valid` (the move free at every instant), and an
arm hit while it stands ends its episode (``collided``, :func:`hit_reward`). The observation
carries ``obstacles`` where they are now, their centres' ``obstacle_velocity`` (N, K, 3) and
the episode's ``time`` (s).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from mammrl.envs.config import EnvConfig
from mammrl.envs.transition import (
    goal_reached,
    goal_reward,
    hit_reward,
    keyed_noise,
    move_valid,
    propose,
    settle,
    step_length,
    timed_move_valid,
    truncated,
)
from mammrl.problem.queries import check_queries
from mammrl.problem.sampling import Stream, sample_queries, stream_generator
from mammrl.scene import Scene
from mammrl.scene.spacetime import scene_step_duration

__all__ = ["TIMED_CHECK_STEP", "MAMEnv", "goal_reached", "goal_reward"]

#: rad: the certified space-time check's spacing when the env config gives no exact_check_step
TIMED_CHECK_STEP = 0.01


class MAMEnv(EnvBase):
    """Batched MAMMDP: ``batch_size=[num_envs]``, everything on ``scene.device``."""

    batch_locked = True

    def __init__(self, scene: Scene, num_envs: int = 1, config: EnvConfig | None = None, seed: int = 0):
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        super().__init__(device=scene.device, batch_size=torch.Size([num_envs]))
        self.scene, self.config = scene, config or EnvConfig.from_file()
        self.num_envs, self.dof = num_envs, scene.dof
        n, d, dev, dt = num_envs, scene.dof, scene.device, scene.dtype
        self._q = torch.zeros(n, d, dtype=dt, device=dev)
        self._goal = torch.zeros(n, d, dtype=dt, device=dev)
        self._steps = torch.zeros(n, dtype=torch.long, device=dev)
        self._path = torch.zeros(n, dtype=dt, device=dev)
        self._done = torch.zeros(n, 3, dtype=torch.bool, device=dev)  # done, terminated, truncated
        self.layouts = scene.layouts
        #: each episode's layout (N, K, 9), on a scene with randomised obstacles; else None
        self._layout = (
            None
            if self.layouts is None
            else torch.as_tensor(self.layouts.nominal, dtype=dt, device=dev).expand(n, -1, -1).clone()
        )
        #: moving obstacles: each episode's phases (N, K), its drawn rows (N, K, 9, the moving
        #: ones about their file centres) and the seconds per step; else None
        self.moving = scene.has_motion
        self._phase = None if not self.moving else torch.zeros(n, self.layouts.shape[0], dtype=dt, device=dev)
        self._base = None if not self.moving else self._layout.clone()
        self._hit = torch.zeros(n, dtype=torch.bool, device=dev)
        self.step_time = (
            scene_step_duration(scene, self.config.alpha, self.config.noise_std) if self.moving else None
        )
        self._pending: tuple[torch.Tensor, ...] | None = None
        #: each episode's own noise stream (``reset_to(noise_keys=...)``), or None: the generator's
        self._noise_keys: np.ndarray | None = None
        self._make_specs()
        self._set_seed(seed)

    # ------------------------------------------------------------------ specs and seeding

    def _make_specs(self) -> None:
        n, d, dev, dt = self.num_envs, self.dof, self.device, self.scene.dtype
        low, high = self.scene.joint_low.expand(n, d), self.scene.joint_high.expand(n, d)

        def joint_box():
            return Bounded(low=low.clone(), high=high.clone(), shape=(n, d), dtype=dt, device=dev)

        def flag():
            return Categorical(2, shape=(n, 1), dtype=torch.bool, device=dev)

        extra = {}
        if self.layouts is not None:
            extra["obstacles"] = Unbounded(shape=(n, *self.layouts.shape), dtype=dt, device=dev)
        if self.moving:
            k = self.layouts.shape[0]
            extra["obstacle_velocity"] = Unbounded(shape=(n, k, 3), dtype=dt, device=dev)
            extra["time"] = Unbounded(shape=(n, 1), dtype=dt, device=dev)
            extra["collided"] = flag()
        self.observation_spec = Composite(
            observation=joint_box(),
            achieved_goal=joint_box(),
            desired_goal=joint_box(),
            path_length=Unbounded(shape=(n, 1), dtype=dt, device=dev),
            success=flag(),
            blocked=flag(),
            **extra,
            shape=(n,),
            device=dev,
        )
        self.action_spec = Bounded(low=-1.0, high=1.0, shape=(n, d), dtype=dt, device=dev)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=dt, device=dev)
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=(n,), device=dev)

    def _set_seed(self, seed: int | None) -> None:
        """Seed the reset draws and the transition noise (the training stream of ``seed``)."""
        self._generator = stream_generator(0 if seed is None else seed, Stream.TRAIN, self.device)

    # ------------------------------------------------------------------ reset

    def reset_to(
        self,
        start: Any,
        goal: Any,
        obstacles: Any = None,
        allow_outside: bool = False,
        noise_keys: np.ndarray | None = None,
        phase: Any = None,
    ) -> TensorDictBase:
        """Reset every episode to the given queries, (N, dof) tensors or arrays each, and on a
        scene with randomised obstacles to the layouts ``obstacles``, (K, 9) for all or
        (N, K, 9) (None: the scene's nominal layout). ``noise_keys`` (N,) uint64: each
        episode's transition noise at its step t is draw 2 t of its own stream
        (:func:`~mammrl.problem.sampling.keyed_normal`), whatever the other episodes are; None
        (the default) draws from the environment's generator. A later reset drops the keys.
        Among moving obstacles ``phase`` gives their phases, (K,) for all or (N, K) (None:
        each range's low end), and the start and goal must be free at t = 0.

        Raises ``ValueError`` for a wrong shape, a start or goal outside the limits or in
        collision (with its layout), a goal already within eta * alpha of its start, or a
        layout that is malformed or, unless ``allow_outside``, outside the scene's ranges.
        """
        lay = None
        if obstacles is not None and self.layouts is None:
            raise ValueError(
                f"reset_to: scene {self.scene.name!r} has no randomised obstacles: it takes no layout"
            )
        if self.layouts is not None:
            given = self.layouts.nominal if obstacles is None else obstacles
            lay = self.layouts.check(given, allow_outside, "reset_to: obstacles", self.num_envs)[0]
            lay = lay.to(device=self.device, dtype=self.scene.dtype)
        if phase is not None and not self.moving:
            raise ValueError(f"reset_to: scene {self.scene.name!r} has no moving obstacle: it takes no phase")
        ph, now = None, lay
        if self.moving:
            ph = self._phases(phase)
            now = self.layouts.at(0.0, ph, lay).to(device=self.device, dtype=self.scene.dtype)
        s, g = check_queries(
            self.scene, start, goal, self.config.goal_tolerance, source="reset_to", obstacles=now
        )
        if s.shape[0] != self.num_envs:
            raise ValueError(f"reset_to: expected {self.num_envs} queries (num_envs), got {s.shape[0]}")
        if noise_keys is not None:
            noise_keys = np.asarray(noise_keys)
            if noise_keys.shape != (self.num_envs,) or noise_keys.dtype != np.uint64:
                raise ValueError(
                    f"reset_to: noise_keys must be uint64 of shape ({self.num_envs},), "
                    f"got {noise_keys.dtype} {noise_keys.shape}"
                )
        self._pending = (s, g, lay, ph)
        try:
            td = self.reset()
        finally:
            self._pending = None
        self._noise_keys = noise_keys
        return td

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        self._noise_keys = None
        if self._pending is not None:
            idx = torch.arange(self.num_envs, device=self.device)
            start, goal, lay, phase = self._pending
        else:
            idx = (
                torch.arange(self.num_envs, device=self.device)
                if mask is None
                else torch.nonzero(mask.reshape(-1)).flatten()
            )
            lay = phase = None
            if self.layouts is not None:  # a new layout per episode, then a query valid in it
                drawn = self.scene.sample_layouts(idx.numel(), generator=self._generator)
                lay = torch.from_numpy(drawn).to(self.scene.dtype).to(self.device)
            if self.moving:
                phase = self.layouts.sample_phases(idx.numel(), self._generator)
            now = lay if phase is None else self._rows(0.0, phase, lay)
            start, goal = sample_queries(
                self.scene, idx.numel(), self._generator, self.config.goal_tolerance, obstacles=now
            )
        if phase is not None:
            self._phase[idx] = phase.to(self._phase)
            self._base[idx] = lay
            self._layout[idx] = self._rows(0.0, phase, lay)
        elif lay is not None:
            self._layout[idx] = lay
        self._q[idx], self._goal[idx] = start, goal
        self._steps[idx] = 0
        self._path[idx] = 0
        self._done[idx] = False
        self._hit[idx] = False
        blocked = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        return self._output(blocked, reward=None)

    # ------------------------------------------------------------------ step

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        a = tensordict.get("action")
        if a.shape != (self.num_envs, self.dof):
            raise ValueError(f"action must have shape ({self.num_envs}, {self.dof}), got {tuple(a.shape)}")
        a = a.to(self.scene.dtype)
        bad = ~torch.isfinite(a).all(-1)
        if bad.any():
            rows = torch.nonzero(bad).flatten()[:10].tolist()
            raise ValueError(f"action contains NaN or inf (rows {rows}, first: {a[rows[0]].tolist()})")
        cfg, q = self.config, self._q
        noise = None
        if cfg.noise_std > 0:
            if self._noise_keys is None:
                noise = torch.randn(q.shape, generator=self._generator, device=self.device, dtype=q.dtype)
            else:
                noise = keyed_noise(
                    self._noise_keys, self._steps.cpu().numpy(), self.dof, self.device, q.dtype
                )
        mask = None if self._layout is None else self.scene.joint_mask(self._layout)
        q_hat = propose(q, a, cfg.alpha, cfg.noise_std, noise, mask)
        if self.moving:
            t = self.time
            step = cfg.exact_check_step or TIMED_CHECK_STEP
            ok, hit = timed_move_valid(self.scene, q, q_hat, t, self.step_time, self._phase, step, self._base)
        else:
            ok = move_valid(self.scene, q, q_hat, cfg.substeps, cfg.exact_check_step, self._layout)
            hit = torch.zeros_like(ok)
        self._q = settle(q, q_hat, ok)
        self._path = self._path + step_length(q, q_hat, ok)
        self._steps = self._steps + 1
        reached = goal_reached(self._q, self._goal, cfg.goal_tolerance) & ~hit
        cut = truncated(self._steps, cfg.max_steps, reached) & ~hit
        self._hit = hit
        self._done = torch.stack((reached | cut | hit, reached | hit, cut), dim=-1)
        reward = goal_reward(reached, q.dtype)
        if self.moving:
            self._layout = self._rows(self.time, self._phase, self._base)
            reward = torch.where(hit, hit_reward(self._steps, cfg.max_steps, q.dtype), reward)
        return self._output(~ok, reward)

    @property
    def time(self) -> torch.Tensor:
        """(N,) seconds since each episode's reset (moving obstacles; else zeros)."""
        return self._steps.to(self.scene.dtype) * (self.step_time or 0.0)

    def _rows(self, t: Any, phase: torch.Tensor, base: torch.Tensor | None) -> torch.Tensor:
        """(N, K, 9) in the scene's dtype: the obstacles at times ``t`` with these phases."""
        return self.layouts.at(t, phase, base).to(device=self.device, dtype=self.scene.dtype)

    def _phases(self, phase: Any) -> torch.Tensor:
        """Given phases as (N, K) float64, checked (None: each range's low end)."""
        try:
            return torch.as_tensor(self.layouts.phases(phase, self.num_envs))
        except ValueError as e:
            raise ValueError(f"reset_to: {e}") from None

    def _output(self, blocked: torch.Tensor, reward: torch.Tensor | None) -> TensorDictBase:
        reached = self._done[:, 1:2] & ~self._hit.unsqueeze(-1)
        out = {
            "observation": self._q.clone(),
            "achieved_goal": self._q.clone(),
            "desired_goal": self._goal.clone(),
            "path_length": self._path.unsqueeze(-1).clone(),
            "success": reached.clone(),
            "blocked": blocked.unsqueeze(-1),
            "done": self._done[:, 0:1].clone(),
            "terminated": self._done[:, 1:2].clone(),
            "truncated": self._done[:, 2:3].clone(),
        }
        if self._layout is not None:
            out["obstacles"] = self._layout.clone()
        if self.moving:
            out["obstacle_velocity"] = self.layouts.velocities(self.time, self._phase, self._base).to(self._q)
            out["time"] = self.time.unsqueeze(-1)
            out["collided"] = self._hit.unsqueeze(-1).clone()
        if reward is not None:
            out["reward"] = reward.unsqueeze(-1)
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    @property
    def goal_tolerance(self) -> float:
        return self.config.goal_tolerance
