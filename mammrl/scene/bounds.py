"""Conservative bounds on where arm boxes can be.

- :func:`arm_box_aabbs`: world AABBs of every arm box over the whole joint range (interval
  arithmetic). Used once, when a scene is built, to drop box pairs that cannot touch for any
  configuration inside the limits. Each joint range is split into ``splits`` sub-intervals
  and forward kinematics is evaluated in midpoint-radius interval arithmetic on every
  sub-box of the arm's joint space, so the bound is rigorous (never misses a reachable
  pose) and tight.
- :func:`lever_arms`: how far any point of a box can travel per radian of each joint, for
  any configuration; what certified segment checks inflate boxes by (``Scene.segment_valid``).
"""

from __future__ import annotations

import itertools

import numpy as np

from mammrl.scene.kinematics import axis_alignment
from mammrl.scene.spec import BASE_FRAME, SceneSpec

__all__ = ["arm_box_aabbs", "lever_arms"]


def _imatmul(am, ar, bm, br):
    """Interval product (A ± ar)(B ± br) in midpoint-radius form; arrays (..., 3, 3)."""
    return am @ bm, np.abs(am) @ br + ar @ np.abs(bm) + ar @ br


def _rz_interval(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint and radius of Rz(q) over q in [lo, hi] (arrays (S,)) -> (S, 3, 3) each."""

    def extremes(f, shift):
        # f = cos: maxima at 2k*pi, minima at (2k+1)*pi; sin is cos shifted by pi/2.
        vlo, vhi = f(lo), f(hi)
        fmin, fmax = np.minimum(vlo, vhi), np.maximum(vlo, vhi)
        k_max = np.ceil((lo - shift) / (2 * np.pi))
        fmax = np.where(shift + 2 * np.pi * k_max <= hi, 1.0, fmax)
        k_min = np.ceil((lo - shift - np.pi) / (2 * np.pi))
        fmin = np.where(shift + np.pi + 2 * np.pi * k_min <= hi, -1.0, fmin)
        return fmin, fmax

    cmin, cmax = extremes(np.cos, 0.0)
    smin, smax = extremes(np.sin, np.pi / 2)
    cm, cr, sm, sr = (cmin + cmax) / 2, (cmax - cmin) / 2, (smin + smax) / 2, (smax - smin) / 2
    zero, one = np.zeros_like(cm), np.ones_like(cm)
    mid = np.stack(
        [np.stack([cm, -sm, zero], -1), np.stack([sm, cm, zero], -1), np.stack([zero, zero, one], -1)], -2
    )
    rad = np.stack(
        [np.stack([cr, sr, zero], -1), np.stack([sr, cr, zero], -1), np.stack([zero, zero, zero], -1)], -2
    )
    return mid, rad


def arm_box_aabbs(spec: SceneSpec, arm_index: int, splits: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """World AABBs of one arm's boxes on each sub-box of its joint space.

    Returns lo, hi of shape (S, nb, 3) with S = splits ** n_joints: for every configuration
    in sub-box s, box k lies inside [lo[s, k], hi[s, k]].
    """
    arm = spec.arms[arm_index]
    at = spec.arm_types[arm.type]
    joints = [f.joint for f in at.frames if f.joint is not None]
    edges = [np.linspace(j.low, j.high, splits + 1) for j in joints]
    cells = np.array(list(itertools.product(range(splits), repeat=len(joints))))  # (S, n)
    q_lo = np.stack([edges[i][cells[:, i]] for i in range(len(joints))], -1)
    q_hi = np.stack([edges[i][cells[:, i] + 1] for i in range(len(joints))], -1)
    n_cells = len(cells)

    rm = np.broadcast_to(np.asarray(arm.rot), (n_cells, 3, 3)).copy()
    rr = np.zeros_like(rm)
    pm = np.broadcast_to(np.asarray(arm.pos), (n_cells, 3)).copy()
    pr = np.zeros_like(pm)
    poses = {BASE_FRAME: (rm, rr, pm, pr)}
    ji = 0
    for f in at.frames:
        pm = pm + rm @ np.asarray(f.pos)
        pr = pr + rr @ np.abs(np.asarray(f.pos))
        rm, rr = rm @ np.asarray(f.rot), rr @ np.abs(np.asarray(f.rot))
        if f.joint is not None:
            p = axis_alignment(np.asarray(f.joint.axis))
            zm, zr = _rz_interval(q_lo[:, ji], q_hi[:, ji])
            rm, rr = _imatmul(rm, rr, p @ zm @ p.T, np.abs(p) @ zr @ np.abs(p.T))
            ji += 1
        poses[f.name] = (rm, rr, pm, pr)

    lo, hi = [], []
    for b in at.boxes:
        rm, rr, pm, pr = poses[b.frame]
        c, h = np.asarray(b.center), np.asarray(b.size) / 2
        mid = pm + rm @ c
        rad = pr + rr @ np.abs(c) + (np.abs(rm) + rr) @ h
        lo.append(mid - rad)
        hi.append(mid + rad)
    return np.stack(lo, 1), np.stack(hi, 1)


def lever_arms(spec: SceneSpec) -> np.ndarray:
    """(K_arm, dof): entry [k, j] bounds the distance from any point of arm box k to the axis
    of joint j, for every configuration (0 where joint j does not move box k).

    A revolute joint turning by dq moves a point at distance r from its axis by at most
    r |dq|, so along any joint-space path from q to q' every point of box k stays within
    ``sum_j L[k, j] |q'_j - q_j|`` of where it started (the velocities of the joints add up).
    The axis of a frame's joint passes through the frame's origin (the joint acts after the
    translation), and a point of a box in frame f lies within ``sum |pos|`` of the frames
    after joint j up to f, plus the box's centre offset and half diagonal, of that origin
    (the triangle inequality), whatever the joints in between do.
    """
    rows = []
    offset = 0
    for arm in spec.arms:
        at = spec.arm_types[arm.type]
        names = [f.name for f in at.frames]
        joint_frames = [i for i, f in enumerate(at.frames) if f.joint is not None]
        for b in at.boxes:
            row = np.zeros(spec.dof)
            if b.frame != BASE_FRAME:
                f = names.index(b.frame)
                reach = np.linalg.norm(b.center) + np.linalg.norm(np.asarray(b.size) / 2)
                for j, i in enumerate(joint_frames):
                    if i <= f:
                        chain = sum(np.linalg.norm(at.frames[k].pos) for k in range(i + 1, f + 1))
                        row[offset + j] = chain + reach
            rows.append(row)
        offset += at.dof
    return np.array(rows).reshape(-1, spec.dof)
