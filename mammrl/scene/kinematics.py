"""Batched forward kinematics of every arm of a scene, in torch.

Each frame is ``parent · translate(t) · rot · R_axis(q)``. A rotation about an arbitrary
axis ``u`` is written ``P · Rz(q) · Pᵀ`` with a constant ``P`` that maps ``z`` to ``u``, so the
only configuration-dependent work per joint is a cos/sin column update of ``R · Rz(q)``.
Arms of the same type are stacked and share one pass over their chain: the Python loop
runs over the chain depth, never over configurations.

The bases are the scene's, or given per configuration (``base``: rotations (m, 3, 3, B) and
positions (m, 3, B) of the m arms, batch-last), so that one scene holds a batch of cells
whose arms stand in other places (:mod:`mammrl.scene.workcells`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from mammrl.scene.frames import FrameTree, axis_alignment
from mammrl.scene.spec import SceneSpec

__all__ = ["Base", "Kinematics", "axis_alignment"]

#: Per-configuration base poses of every arm, batch-last: rotations (m, 3, 3, B), positions (m, 3, B).
Base = tuple[torch.Tensor, torch.Tensor]


@dataclass
class _Frame:
    t: torch.Tensor  # (3,)
    pre: torch.Tensor | None  # rot · P, None when identity
    post: torch.Tensor | None  # Pᵀ, None when identity
    joint: int | None  # joint index inside the arm type


@dataclass
class _Group:
    """All arms of one arm type, stacked along a leading arm axis."""

    arms: list[int]  # scene arm indices
    arm_index: torch.Tensor  # the same, as a tensor (rows of a Base)
    dof_index: torch.Tensor  # (m_g, n) columns of q that drive these arms
    base_rot: torch.Tensor  # (m_g, 3, 3)
    base_pos: torch.Tensor  # (m_g, 3)
    frames: list[_Frame]
    box_frame: list[int]  # per box: frame index, -1 for the base frame
    box_center: torch.Tensor  # (nb, 3)
    # The hot path: per moving frame that carries boxes, its index, the boxes' local
    # indices, centres (nb_f, 3) and half sizes (nb_f, 3).
    box_frames: list[tuple[int, list[int], torch.Tensor, torch.Tensor]]


class Kinematics:
    """World poses of every frame and every arm box, batched over configurations."""

    def __init__(
        self,
        spec: SceneSpec,
        device: torch.device | str = "cpu",
        dtype=torch.float32,
        tree: FrameTree | None = None,
    ):
        """``tree``: the scene's frame tree (:class:`~mammrl.scene.frames.FrameTree`), built
        from ``spec`` when not given; arms of one type are stacked into one group."""
        self.device, self.dtype = torch.device(device), dtype
        tree = FrameTree.from_spec(spec) if tree is None else tree

        def tensor(x):
            return torch.as_tensor(np.asarray(x, dtype=np.float64), dtype=dtype, device=self.device)

        def optional(m):  # None when the identity
            return None if np.allclose(m, np.eye(3)) else tensor(m)

        self.dof = int((tree.joint >= 0).sum())
        first_box = spec.box_offsets()
        self.groups: list[_Group] = []
        for type_name, arm_type in spec.arm_types.items():
            arms = [i for i, a in enumerate(spec.arms) if a.type == type_name]
            if not arms:
                continue
            # the type's frames and boxes, read from its first arm (every arm of it has the same)
            base, offset = tree.arm_frame[arms[0]], tree.dof_offset[arms[0]]
            rows = range(base + 1, base + 1 + len(arm_type.frames))
            frames = [
                _Frame(
                    tensor(tree.t[r]),
                    optional(tree.pre[r]),
                    optional(tree.post[r]),
                    None if tree.joint[r] < 0 else int(tree.joint[r]) - offset,
                )
                for r in rows
            ]
            boxes = slice(first_box[arms[0]], first_box[arms[0] + 1])
            box_frame = [int(f) - base - 1 for f in tree.box_frame[boxes]]  # -1: the base frame
            centre, half = tree.box_centre[boxes], tree.box_half[boxes]
            first_joint = next(j for j, f in enumerate(frames) if f.joint is not None)
            box_frames = []
            for j in range(first_joint, len(frames)):
                local = [k for k, f in enumerate(box_frame) if f == j]
                if local:
                    box_frames.append((j, local, tensor(centre[local]), tensor(half[local])))
            self.groups.append(
                _Group(
                    arms=arms,
                    arm_index=torch.tensor(arms, dtype=torch.long, device=self.device),
                    dof_index=torch.tensor(
                        [[tree.dof_offset[i] + j for j in range(arm_type.dof)] for i in arms],
                        device=self.device,
                    ),
                    base_rot=tensor([tree.pre[tree.arm_frame[i]] for i in arms]),
                    base_pos=tensor([tree.t[tree.arm_frame[i]] for i in arms]),
                    frames=frames,
                    box_frame=box_frame,
                    box_center=tensor(centre),
                    box_frames=box_frames,
                )
            )
        self.num_arms = len(spec.arms)
        # Moving boxes in hot-path order (group, arm, frame, box): (arm index, local box index),
        # and for each the row of its frame in moving_boxes()'s frame rotations.
        self.moving_boxes: list[tuple[int, int]] = []
        frame_row, offset = [], 0
        for g in self.groups:
            nf = len(g.box_frames)
            for j, arm in enumerate(g.arms):
                for fi, (_, local, _, _) in enumerate(g.box_frames):
                    self.moving_boxes += [(arm, k) for k in local]
                    frame_row += [offset + j * nf + fi] * len(local)
            offset += len(g.arms) * nf
        self.moving_box_frame = torch.tensor(frame_row, dtype=torch.long, device=self.device)

    def _base(self, g: _Group, base: Base | None) -> Base:
        """The group's base poses, batch-last: (m_g, 3, 3, B or 1), (m_g, 3, B or 1)."""
        if base is None:
            return g.base_rot.unsqueeze(-1), g.base_pos.unsqueeze(-1)
        return base[0][g.arm_index], base[1][g.arm_index]

    def _group_frames(
        self, g: _Group, qt: torch.Tensor, base: Base | None = None
    ) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        """Frame poses of one group, batch-last: per frame (m_g, 3, B) and (m_g, 3, 3, B).

        Until the first joint the batch axis has size 1 (broadcast) unless the bases are given
        per configuration, so static frames cost nothing.
        """
        qa = qt[g.dof_index]  # (m_g, n, B)
        rot, pos = self._base(g, base)
        rots, poss = [], []
        for f in g.frames:
            pos = pos + _rot_vec(rot, f.t)
            if f.pre is not None:
                rot = _rot_mat(rot, f.pre)
            if f.joint is not None:
                a = qa[:, f.joint].unsqueeze(1)  # (m_g, 1, B)
                c, s = torch.cos(a), torch.sin(a)
                x, y = rot[:, :, 0], rot[:, :, 1]
                x, y = c * x + s * y, c * y - s * x
                rot = torch.stack((x, y, rot[:, :, 2].expand_as(x)), dim=2)
                if f.post is not None:
                    rot = _rot_mat(rot, f.post)
            rots.append(rot)
            poss.append(pos)
        return poss, rots

    def frames(self, q: torch.Tensor, base: Base | None = None) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Per arm, the world positions (B, F, 3) and rotations (B, F, 3, 3) of its frames."""
        qt, batch = q.T, q.shape[0]
        out: list = [None] * self.num_arms
        for g in self.groups:
            poss, rots = self._group_frames(g, qt, base)
            for j, arm in enumerate(g.arms):
                pos = torch.stack([p[j].expand(3, batch) for p in poss]).permute(2, 0, 1)
                rot = torch.stack([r[j].expand(3, 3, batch) for r in rots]).permute(3, 0, 1, 2)
                out[arm] = (pos, rot)
        return out

    def moving_box_geometry(
        self, qt: torch.Tensor, base: Base | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The collision hot path, batch-last, for qt (dof, B): centres (D, 3, B) and world
        AABB half extents (D, 3, B) of the moving boxes (order: ``moving_boxes``), and the
        rotations (F, 3, 3, B) of their frames (row of each box: ``moving_box_frame``)."""
        centres, extents, rots = [], [], []
        for g in self.groups:
            poss, frame_rots = self._group_frames(g, qt, base)
            cs, es = zip(
                *(_frame_boxes(frame_rots[j], poss[j], c, h) for j, _, c, h in g.box_frames), strict=True
            )
            centres.append(torch.cat(cs, dim=1).flatten(0, 1))
            extents.append(torch.cat(es, dim=1).flatten(0, 1))
            rots.append(torch.stack([frame_rots[j] for j, _, _, _ in g.box_frames], dim=1).flatten(0, 1))
        if len(self.groups) == 1:
            return centres[0], extents[0], rots[0]
        return torch.cat(centres), torch.cat(extents), torch.cat(rots)

    def arm_boxes(self, qt: torch.Tensor, base: Base | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """World centres (K_arm, 3, B) and rotations (K_arm, 3, 3, B) of all arm boxes, batch-last,
        arm-major (each arm's boxes in its type's order). ``qt`` is (dof, B)."""
        batch = qt.shape[1]
        per_arm: list = [None] * self.num_arms
        for g in self.groups:
            poss, rots = self._group_frames(g, qt, base)
            base_rot, base_pos = self._base(g, base)
            cen, rot = [], []
            for k, c in zip(g.box_frame, g.box_center, strict=True):
                r, p = (base_rot, base_pos) if k < 0 else (rots[k], poss[k])
                rot.append(r.expand(-1, 3, 3, batch))
                cen.append((p + _rot_vec(r, c)).expand(-1, 3, batch))
            cen_t, rot_t = torch.stack(cen, dim=1), torch.stack(rot, dim=1)  # (m_g, nb, ...)
            if len(self.groups) == 1:  # arms already in scene order
                return cen_t.flatten(0, 1), rot_t.flatten(0, 1)
            for j, arm in enumerate(g.arms):
                per_arm[arm] = (cen_t[j], rot_t[j])
        return torch.cat([c for c, _ in per_arm]), torch.cat([r for _, r in per_arm])


def _frame_boxes(rot: torch.Tensor, pos: torch.Tensor, centre: torch.Tensor, half: torch.Tensor):
    """Centres and AABB half extents of the boxes of one frame, for all arms of a group:
    rot (m, 3, 3, B), pos (m, 3, B), centre and half (nb, 3) -> (m, nb, 3, B) each."""
    c = centre[None, :, None, :, None]
    h = half[None, :, None, :, None]
    r = rot.unsqueeze(1)
    return pos.unsqueeze(1) + (r * c).sum(3), (r.abs() * h).sum(3)


def _rot_vec(rot: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``rot @ v`` for batch-last rotations (..., 3, 3, B) and a constant vector (3,) -> (..., 3, B)."""
    return rot[..., :, 0, :] * v[0] + rot[..., :, 1, :] * v[1] + rot[..., :, 2, :] * v[2]


def _rot_mat(rot: torch.Tensor, m: torch.Tensor) -> torch.Tensor:
    """``rot @ m`` for batch-last rotations (..., 3, 3, B) and a constant matrix (3, 3)."""
    return (rot.unsqueeze(-2) * m.unsqueeze(-1)).sum(-3)
