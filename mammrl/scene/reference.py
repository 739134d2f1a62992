"""A MuJoCo-based reference checker: mj_kinematics + mj_collision on the scene's MJCF.

Exact and independent of the torch code (only the scene spec is shared), one configuration
at a time in a Python loop: the ground truth that tests and benchmarks compare against.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from dm_control import mjcf

from mammrl.scene.mjcf import build_mjcf, qpos_addresses
from mammrl.scene.spec import SceneSpec
from mammrl.validation import as_batch

__all__ = ["MujocoChecker"]


class MujocoChecker:
    """Collision queries and body poses from MuJoCo, for a scene spec."""

    def __init__(self, spec: SceneSpec):
        self.spec = spec
        self.physics = mjcf.Physics.from_mjcf_model(build_mjcf(spec))
        self.model, self.data = self.physics.model.ptr, self.physics.data.ptr
        self.qpos_adr = qpos_addresses(self.model, [name for name, _, _ in spec.joints()])
        self.dof = len(self.qpos_adr)
        self._pairs = [
            (int(self.model.pair_geom1[i]), int(self.model.pair_geom2[i])) for i in range(self.model.npair)
        ]

    def _set(self, q: np.ndarray) -> None:
        self.data.qpos[self.qpos_adr] = q
        mujoco.mj_kinematics(self.model, self.data)

    def _as_numpy(self, q: Any) -> np.ndarray:
        return as_batch(q, self.dof, dtype=_f64())[0].numpy()

    def in_collision(self, q: Any) -> np.ndarray:
        """bool (B,): MuJoCo finds at least one contact among the scene's checked pairs."""
        qs = self._as_numpy(q)
        out = np.empty(len(qs), dtype=bool)
        m, d = self.model, self.data
        for i, qi in enumerate(qs):
            self._set(qi)
            mujoco.mj_collision(m, d)
            out[i] = d.ncon > 0
        return out

    def contact_pairs(self, q: Any) -> list[set[frozenset[str]]]:
        """For each configuration, the pairs of MuJoCo geoms (by name) in contact: the oracle
        for :meth:`Scene.colliding_pairs` (a pair may hold several contacts, hence sets)."""
        m, d = self.model, self.data
        out = []
        for qi in self._as_numpy(q):
            self._set(qi)
            mujoco.mj_collision(m, d)
            name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(g))  # noqa: E731
            out.append({frozenset((name(c.geom1), name(c.geom2))) for c in d.contact[: d.ncon]})
        return out

    def min_distance(self, q: Any, distmax: float = 0.05) -> np.ndarray:
        """(B,) smallest signed distance over the checked pairs (negative: penetration),
        capped at ``distmax``."""
        qs = self._as_numpy(q)
        out = np.empty(len(qs))
        fromto = np.zeros(6)
        for i, qi in enumerate(qs):
            self._set(qi)
            out[i] = min(
                mujoco.mj_geomDistance(self.model, self.data, g1, g2, distmax, fromto)
                for g1, g2 in self._pairs
            )
        return out

    def body_pose(self, q: Any, body: str) -> tuple[np.ndarray, np.ndarray]:
        """World position (B, 3) and rotation (B, 3, 3) of a body (``<arm>_<frame>``)."""
        qs = self._as_numpy(q)
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0:
            raise KeyError(f"no body named {body!r} in the MJCF model")
        pos, rot = np.empty((len(qs), 3)), np.empty((len(qs), 3, 3))
        for i, qi in enumerate(qs):
            self._set(qi)
            pos[i] = self.data.xpos[bid]
            rot[i] = self.data.xmat[bid].reshape(3, 3)
        return pos, rot


def _f64():
    import torch

    return torch.float64
