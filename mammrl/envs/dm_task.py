"""The MAMMDP as a dm_control task over the scene's MJCF physics: the reference backend.

One episode at a time, with MuJoCo (mj_kinematics + mj_collision on the scene's explicit
contact pairs) doing every limit and collision check. It implements exactly the rules of
:mod:`mammrl.envs.mammdp`, independently of the torch code, so the two backends can be
tested against each other. Wrapped for TorchRL by :class:`DMControlMAMEnv`.
"""

from __future__ import annotations

import collections
from typing import Any

import mujoco
import numpy as np
import torch
from dm_control import mjcf
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs
from torchrl.envs import DMControlWrapper

from mammrl.envs.config import EnvConfig
from mammrl.envs.mammdp import goal_reached, goal_reward
from mammrl.problem.queries import check_queries
from mammrl.scene import Scene
from mammrl.scene.mjcf import build_mjcf, qpos_addresses
from mammrl.validation import as_batch

__all__ = ["DMControlMAMEnv", "MAMTask", "make_dm_control_env"]

_MAX_ROUNDS = 100_000


class MAMTask(base.Task):
    """The MAMMDP on a ``mjcf.Physics``; ``self.random`` (set by the seed) drives resets and noise."""

    def __init__(self, joint_names: list[str], low, high, config: EnvConfig, random=None):
        super().__init__(random=random)
        self.config = config
        self._joint_names = joint_names
        self._low, self._high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
        self.dof = len(joint_names)
        self._query: tuple[np.ndarray, np.ndarray] | None = None
        self._q = np.zeros(self.dof)
        self._goal = np.zeros(self.dof)
        self._t = 0
        self._path = 0.0
        self._adr = None

    # ------------------------------------------------------------------ MuJoCo checks

    def _set(self, physics, q: np.ndarray) -> None:
        if self._adr is None:
            self._adr = qpos_addresses(physics.model.ptr, self._joint_names)
        physics.data.qpos[self._adr] = q
        physics.data.qvel[:] = 0
        mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)

    def valid(self, physics, q: np.ndarray) -> bool:
        if not (np.all(q > self._low) and np.all(q < self._high)):
            return False
        self._set(physics, q)
        mujoco.mj_collision(physics.model.ptr, physics.data.ptr)
        return physics.data.ptr.ncon == 0

    def _draw_valid(self, physics, avoid: np.ndarray | None = None) -> np.ndarray:
        for _ in range(_MAX_ROUNDS):
            q = self.random.uniform(self._low, self._high)
            if self.valid(physics, q) and (
                avoid is None or np.linalg.norm(q - avoid) > self.config.goal_tolerance
            ):
                return q
        raise RuntimeError("could not draw a valid configuration")

    # ------------------------------------------------------------------ control.Task

    def set_query(self, start: np.ndarray, goal: np.ndarray) -> None:
        """Use this (start, goal) for the next episode instead of a random draw."""
        self._query = (np.array(start, dtype=np.float64), np.array(goal, dtype=np.float64))

    def initialize_episode(self, physics) -> None:
        if self._query is not None:
            (self._q, self._goal), self._query = self._query, None
        else:
            self._q = self._draw_valid(physics)
            self._goal = self._draw_valid(physics, avoid=self._q)
        self._t, self._path = 0, 0.0
        self._set(physics, self._q)

    def before_step(self, action, physics) -> None:
        cfg = self.config
        a = np.asarray(action, dtype=np.float64)
        a = a / max(1.0, float(np.linalg.norm(a)))
        q_hat = self._q + cfg.alpha * a
        if cfg.noise_std > 0:
            q_hat = q_hat + self.random.normal(0.0, cfg.noise_std, self.dof)
        move = q_hat - self._q
        points = [self._q + (k / cfg.substeps) * move for k in range(1, cfg.substeps + 1)]
        if cfg.exact_check_step is not None:
            n = max(1, int(np.ceil(np.linalg.norm(move) / cfg.exact_check_step)))
            points += [self._q + (i / n) * move for i in range(n + 1)]
        if all(self.valid(physics, p) for p in points):
            self._q = q_hat
            self._path += float(np.linalg.norm(move))
        self._t += 1
        self._set(physics, self._q)

    def after_step(self, physics) -> None:
        self._set(physics, self._q)  # the physics step must not move the arms

    def _reached(self) -> bool:
        q, goal = torch.from_numpy(self._q), torch.from_numpy(self._goal)
        return bool(goal_reached(q, goal, self.config.goal_tolerance))

    def get_observation(self, physics) -> collections.OrderedDict:
        return collections.OrderedDict(
            observation=self._q.copy(),
            achieved_goal=self._q.copy(),
            desired_goal=self._goal.copy(),
            path_length=np.array([self._path]),
        )

    def get_reward(self, physics) -> float:
        return float(goal_reward(torch.tensor(self._reached())))

    def get_termination(self, physics) -> float | None:
        if self._reached():
            return 0.0  # terminated: dm_env LAST with discount 0
        if self._t >= self.config.max_steps:
            return 1.0  # truncated: LAST with discount 1
        return None

    def action_spec(self, physics) -> specs.BoundedArray:
        return specs.BoundedArray((self.dof,), np.float64, -1.0, 1.0, name="action")


class DMControlMAMEnv(DMControlWrapper):
    """TorchRL's :class:`DMControlWrapper` around a :class:`MAMTask` environment, plus ``reset_to``."""

    def __init__(self, env: control.Environment, scene: Scene, **kwargs):
        self.scene = scene
        super().__init__(env, **kwargs)

    def reset_to(self, start: Any, goal: Any):
        """Reset to one query: (dof,) or (1, dof) start and goal."""
        check_queries(self.scene, start, goal, self._env.task.config.goal_tolerance, source="reset_to")
        s = as_batch(start, self.scene.dof, name="start", dtype=torch.float64)[0]
        g = as_batch(goal, self.scene.dof, name="goal", dtype=torch.float64)[0]
        if s.shape[0] != 1:
            raise ValueError(f"reset_to: the dm_control backend runs one episode, got {s.shape[0]} queries")
        self._env.task.set_query(s[0].numpy(), g[0].numpy())
        return self.reset()


def make_dm_control_env(scene: Scene, config: EnvConfig, seed: int = 0) -> DMControlMAMEnv:
    """The reference backend for ``scene``: one episode at a time, MuJoCo checks."""
    root = build_mjcf(scene.spec)
    physics = mjcf.Physics.from_mjcf_model(root)
    names, low, high = zip(*scene.spec.joints(), strict=True)  # float64 limits, as written in the file
    task = MAMTask(names, low, high, config, random=np.random.RandomState(seed))
    env = control.Environment(physics, task, n_sub_steps=1)  # the task keeps its own step limit
    torchrl_env = DMControlMAMEnv(env, scene)
    torchrl_env.set_seed(seed)
    return torchrl_env
