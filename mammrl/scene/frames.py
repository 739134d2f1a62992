"""The frame tree of a scene's arms, derived once from its spec, in float64 numpy.

Each arm is a base frame (the arm's pose) followed by its type's frames, a serial chain:
frame ``f`` is ``parent · translate(t) · pre · Rz(q_joint) · post``. A joint about axis
``u = P e_z`` (``P``: :func:`axis_alignment`) has ``pre = rot · P`` and ``post = Pᵀ``, so the only
configuration-dependent work per joint is a rotation about z; a frame without a joint has
``pre = rot`` and ``post = I``. Both checkers walk this tree: the torch kinematics
(:class:`~mammrl.scene.kinematics.Kinematics`) and the compiled one
(:mod:`mammrl.scene.compiled`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mammrl.scene.spec import BASE_FRAME, SceneSpec

__all__ = ["FrameTree", "axis_alignment"]


def axis_alignment(axis: np.ndarray) -> np.ndarray:
    """A rotation ``P`` with ``P @ e_z = axis`` (identity when the axis is already z)."""
    z = np.array([0.0, 0.0, 1.0])
    u = np.asarray(axis, dtype=np.float64)
    c = float(np.dot(z, u))
    if c > 1 - 1e-12:
        return np.eye(3)
    if c < -1 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])  # rotation by pi about x
    v = np.cross(z, u)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


@dataclass(frozen=True, eq=False)
class FrameTree:
    """Frames of every arm (arm-major: base frame, then the type's frames) and the arm boxes.

    Per frame (F,): ``parent`` (-1 for a base frame), ``t`` (F, 3), ``pre`` and ``post``
    (F, 3, 3), ``joint``: the column of q that turns it (-1: none). ``arm_frame[i]``: arm i's
    base frame; ``dof_offset[i]``: its first column of q. Per arm box (K_arm,), arm-major:
    ``box_frame`` (its frame), ``box_centre`` (K_arm, 3) in that frame, ``box_half`` (K_arm, 3),
    ``box_static``: fixed for every q (in a frame before the arm's first joint)."""

    parent: np.ndarray
    t: np.ndarray
    pre: np.ndarray
    post: np.ndarray
    joint: np.ndarray
    arm_frame: tuple[int, ...]
    dof_offset: tuple[int, ...]
    box_frame: np.ndarray
    box_centre: np.ndarray
    box_half: np.ndarray
    box_static: np.ndarray

    @classmethod
    def from_spec(cls, spec: SceneSpec) -> FrameTree:
        parent, t, pre, post, joint = [], [], [], [], []
        arm_frame, dof_offset = [], []
        box_frame, box_centre, box_half, box_static = [], [], [], []
        dof = 0
        for arm in spec.arms:
            at = spec.arm_types[arm.type]
            base = len(parent)
            arm_frame.append(base)
            dof_offset.append(dof)
            parent.append(-1)
            t.append(arm.pos)
            pre.append(arm.rot)
            post.append(np.eye(3))
            joint.append(-1)
            ji = 0
            for f in at.frames:
                parent.append(len(parent) - 1)
                t.append(f.pos)
                if f.joint is not None:
                    p = axis_alignment(np.asarray(f.joint.axis))
                    pre.append(np.asarray(f.rot) @ p)
                    post.append(p.T)
                    joint.append(dof + ji)
                    ji += 1
                else:
                    pre.append(f.rot)
                    post.append(np.eye(3))
                    joint.append(-1)
            names = [BASE_FRAME] + [f.name for f in at.frames]
            first_joint = 1 + next(i for i, f in enumerate(at.frames) if f.joint is not None)
            for b in at.boxes:
                local = names.index(b.frame)
                box_frame.append(base + local)
                box_centre.append(b.center)
                box_half.append(np.asarray(b.size) / 2)
                box_static.append(local < first_joint)
            dof += at.dof
        f64 = np.float64
        return cls(
            parent=np.array(parent, dtype=np.int64),
            t=np.array(t, dtype=f64).reshape(-1, 3),
            pre=np.array(pre, dtype=f64).reshape(-1, 3, 3),
            post=np.array(post, dtype=f64).reshape(-1, 3, 3),
            joint=np.array(joint, dtype=np.int64),
            arm_frame=tuple(arm_frame),
            dof_offset=tuple(dof_offset),
            box_frame=np.array(box_frame, dtype=np.int64),
            box_centre=np.array(box_centre, dtype=f64).reshape(-1, 3),
            box_half=np.array(box_half, dtype=f64).reshape(-1, 3),
            box_static=np.array(box_static, dtype=bool),
        )
