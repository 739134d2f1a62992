"""An arm-structured network: one encoder shared by every arm, attention across the arms.

Each arm is a token built from its own joints (scaled q, goal and the move left, as in
:class:`~mammrl.agents.networks.GoalInput`), its share of the action (for Q) and its base
pose (position and the first two columns of its rotation). One encoder MLP maps every token,
``layers`` pre-norm self-attention blocks let the arms see each other, and then either a
per-arm head writes each arm's share of the output (the actor) or the mean over the arms
goes through a head MLP (Q and V). No weight depends on the number of arms, so a bare
network built for m arms loads the weights (``state_dict``) of one built for another m (Ha
et al. 2020 and the graph-network planners use the same idea); every arm needs the same
number of joints. A loss module stores the scene's buffers with the weights, so moving a
trained algorithm to another arm count means loading its networks' weights into a new one.

With ``obstacles`` the network also reads the cell's boxes, each a token of its own (centre
and half size in metres, the first two columns of its rotation), its encoder another MLP,
and attention runs over the arm and box tokens together; the heads read the arm tokens.
Positions are then taken from the cell's centre (the mean of its bases), so that a cell
reads the same wherever it stands. The fixed boxes come from the scene, a layout's from the
``obstacles`` input; the floor is left out (every cell has one). No weight depends on the
number of boxes either.

On a family's template (:class:`~mammrl.scene.cells.CellScene`) the ``obstacles`` input is the
cell itself: each arm's base and each box come from the cell's rows, the empty slots are
masked out of the attention (as keys) and out of the critics' mean, so that the same weights
read a cell of 2 arms and one box and a cell of 6 arms and 4 boxes, and load into the network
of any fixed cell (``rebind``).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

__all__ = ["ArmAttentionNet", "arm_layout", "box_tokens"]

BASE_FEATURES = 9  # base position (3) and the first two columns of its rotation (6)
BOX_FEATURES = 12  # box centre (3), half size (3), the first two columns of its rotation (6)
_METRES = 0.5  # positions and sizes over this: about [-1, 1] in a cell


def arm_layout(scene) -> tuple[int, int, torch.Tensor]:
    """(arms, joints per arm, base features (arms, 9)) of a scene whose arms all have the
    same number of joints; a ``ValueError`` names the arms otherwise."""
    spec = scene.spec
    dofs = {a.name: spec.arm_types[a.type].dof for a in spec.arms}
    if len(set(dofs.values())) != 1:
        raise ValueError(
            f"network.arch=arms needs arms with equal joint counts; scene {scene.name!r} has {dofs}"
        )
    base = [np.concatenate([a.pos, np.asarray(a.rot)[:, 0], np.asarray(a.rot)[:, 1]]) for a in spec.arms]
    base_t = torch.tensor(np.array(base), dtype=scene.dtype, device=scene.device)
    return len(spec.arms), next(iter(dofs.values())), base_t


def box_tokens(scene) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """What a network reading obstacles takes of its scene: the cell's centre (3,) (the mean
    of its bases, on the floor), the fixed boxes' tokens (F, 12) and the indices of the
    layout's rows that are boxes; the floor is left out."""
    from mammrl.scene.workcells import is_floor

    spec, centre = scene.spec, np.zeros(3)
    centre[:2] = np.mean([a.pos[:2] for a in spec.arms], axis=0)
    drawn = set(spec.randomised)
    fixed = np.array(
        [
            [
                *(np.asarray(o.center) - centre),
                *(np.asarray(o.size) / 2),
                *np.asarray(o.rot)[:, 0],
                *np.asarray(o.rot)[:, 1],
            ]
            for i, o in enumerate(spec.obstacles)
            if i not in drawn and not is_floor(o)
        ]
    ).reshape(-1, BOX_FEATURES)
    fixed[:, :6] /= _METRES
    rows = [k for k, i in enumerate(spec.randomised) if not is_floor(spec.obstacles[i])]
    return (
        torch.tensor(centre, dtype=scene.dtype, device=scene.device),
        torch.tensor(fixed, dtype=scene.dtype, device=scene.device),
        torch.tensor(rows, dtype=torch.long, device=scene.device),
    )


class _Attention(nn.Module):
    """Pre-norm multi-head self-attention over the arm axis, then a feed-forward layer."""

    def __init__(self, dim: int, heads: int, activation: type[nn.Module]):
        super().__init__()
        if dim % heads:
            raise ValueError(f"network.arm_embed={dim} must be a multiple of network.attention_heads={heads}")
        self.heads = heads
        self.norm1, self.norm2 = nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.qkv, self.out = nn.Linear(dim, 3 * dim), nn.Linear(dim, dim)
        self.ff = nn.Sequential(nn.Linear(dim, 2 * dim), activation(), nn.Linear(2 * dim, dim))

    def forward(self, x: torch.Tensor, present: torch.Tensor | None = None) -> torch.Tensor:  # (..., m, d)
        """``present`` (..., m) bool: the tokens that others attend to (None: all)."""
        *batch, m, d = x.shape
        q, k, v = self.qkv(self.norm1(x)).reshape(*batch, m, 3, self.heads, d // self.heads).unbind(-3)
        q, k, v = (t.transpose(-3, -2) for t in (q, k, v))  # (..., heads, m, d / heads)
        logits = q @ k.transpose(-1, -2) / math.sqrt(d // self.heads)
        if present is not None:
            logits = logits.masked_fill(~present[..., None, None, :], float("-inf"))
        w = torch.softmax(logits, dim=-1)
        x = x + self.out((w @ v).transpose(-3, -2).reshape(*batch, m, d))
        return x + self.ff(self.norm2(x))


class ArmAttentionNet(nn.Module):
    """``forward(q, goal[, layout][, action]) -> (..., out)``; ``per_arm`` outputs are laid out
    as ``per_arm`` blocks of dof numbers in joint order (e.g. [loc, scale] of the actor)."""

    def __init__(
        self,
        scene,
        alpha: float,
        features: list[str],
        encoder_cells: list[int],
        embed: int,
        layers: int,
        heads: int,
        activation: type[nn.Module],
        action_in: bool = False,
        per_arm: int = 0,
        pooled_out: int = 0,
        obstacles: bool = False,
    ):
        super().__init__()
        from torchrl.modules import MLP

        self.obstacles = bool(obstacles)
        if scene.layouts is not None and (not self.obstacles or scene.layouts.moving):
            what = (
                "moving obstacles"
                if scene.layouts.moving
                else "a layout without network.obstacle_tokens=true"
            )
            raise ValueError(f"network.arch=arms does not read {what}; scene {scene.name!r} has them")
        self.takes_layout = scene.layouts is not None
        self.reads_cells = scene.cells is not None
        if self.reads_cells and not self.obstacles:
            raise ValueError(
                f"scene {scene.name!r} is a family of cells: network.arch=arms needs "
                "network.obstacle_tokens=true to read them"
            )
        self._bind(scene)
        self.alpha, self.features, self.per_arm = float(alpha), list(features), per_arm
        n_in = self.joints * (len(features) + int(action_in)) + BASE_FEATURES
        self.encoder = MLP(
            in_features=n_in, out_features=embed, num_cells=list(encoder_cells), activation_class=activation
        )
        if self.obstacles:
            self.box_encoder = MLP(
                in_features=BOX_FEATURES,
                out_features=embed,
                num_cells=list(encoder_cells),
                activation_class=activation,
            )
        self.blocks = nn.ModuleList(_Attention(embed, heads, activation) for _ in range(layers))
        if per_arm:
            self.head = nn.Linear(embed, per_arm * self.joints)
        else:
            self.head = MLP(
                in_features=embed, out_features=pooled_out, num_cells=[embed], activation_class=activation
            )

    def _bind(self, scene) -> None:
        """The scene's own numbers, not weights: buffers kept out of the state dict, so that
        the weights of one cell load into a network for another."""
        self.arms, self.joints, base = arm_layout(scene)
        buffers = {
            "base": base,
            "centre": (scene.joint_low + scene.joint_high) / 2,
            "radius": (scene.joint_high - scene.joint_low) / 2,
        }
        if self.reads_cells:  # every base and box comes from the cell's rows
            m = scene.cells.num_arms
            rows = torch.arange(m, m + scene.cells.num_boxes, device=scene.device)
            zero = torch.zeros(3, dtype=scene.dtype, device=scene.device)
            fixed = torch.zeros(0, BOX_FEATURES, dtype=scene.dtype, device=scene.device)
            buffers.update(base=torch.zeros_like(base), cell_centre=zero, fixed_boxes=fixed, box_rows=rows)
        elif self.obstacles:
            cell, fixed, rows = box_tokens(scene)
            base = base.clone()
            base[:, :3] = (base[:, :3] - cell) / _METRES
            buffers.update(base=base, cell_centre=cell, fixed_boxes=fixed, box_rows=rows)
        for name, value in buffers.items():
            if name in self._buffers:
                setattr(self, name, value.to(self._buffers[name].device))
            else:
                self.register_buffer(name, value, persistent=False)

    def rebind(self, scene) -> ArmAttentionNet:
        """The same weights for another scene's arms (any number, same joints per arm) and
        boxes; for a bare network, not one a loss module has taken its parameters from."""
        joints = arm_layout(scene)[1]
        if joints != self.joints:
            raise ValueError(
                f"these weights are for arms of {self.joints} joints, scene {scene.name!r} has {joints}"
            )
        if (scene.cells is not None) != self.reads_cells:
            raise ValueError(
                f"these weights were bound to {'a family' if self.reads_cells else 'one cell'}; rebind "
                f"builds a network for scene {scene.name!r} and loads them instead"
            )
        if (scene.layouts is not None) != self.takes_layout:
            raise ValueError(
                f"these weights read {'a' if self.takes_layout else 'no'} layout; scene {scene.name!r} "
                f"draws {'one' if scene.layouts is not None else 'none'}"
            )
        self._bind(scene)
        return self

    def _cell(self, cells: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """From a family's cells (..., M + R, 9): the base features (..., M, 9) from the cell's
        centre (the mean of its bases), that centre (..., 3), and bool (..., M): arms there."""
        from mammrl.scene.layouts import rpy_matrices

        arms = cells[..., : self.arms, :].to(self.fixed_boxes.dtype)
        here = arms[..., 3] > 0
        weight = here.to(arms.dtype)[..., None]
        centre = (arms[..., 0:3] * weight).sum(-2) / weight.sum(-2).clamp(min=1.0)
        centre = centre * torch.tensor([1.0, 1.0, 0.0], dtype=arms.dtype, device=arms.device)
        rot = rpy_matrices(arms[..., 6:9])
        pos = (arms[..., 0:3] - centre[..., None, :]) / _METRES
        return torch.cat([pos, rot[..., :, 0], rot[..., :, 1]], -1), centre, here

    def _boxes(
        self, batch: tuple[int, ...], layout: torch.Tensor | None, centre: torch.Tensor | None = None
    ) -> torch.Tensor:
        """(..., k, 12) box tokens: the fixed boxes, then the layout's rows that are boxes
        (positions from ``centre`` (..., 3), the cell's, else the scene's)."""
        from mammrl.scene.layouts import rpy_matrices

        parts = [self.fixed_boxes.expand(*batch, *self.fixed_boxes.shape)]
        if layout is not None:
            rows = layout.to(self.fixed_boxes.dtype)[..., self.box_rows, :]
            rot = rpy_matrices(rows[..., 6:9])
            at = self.cell_centre if centre is None else centre[..., None, :]
            centre = (rows[..., 0:3] - at) / _METRES
            parts.append(
                torch.cat([centre, rows[..., 3:6] / (2 * _METRES), rot[..., :, 0], rot[..., :, 1]], -1)
            )
        return torch.cat(parts, dim=-2)

    def forward(self, q: torch.Tensor, goal: torch.Tensor, *rest: torch.Tensor) -> torch.Tensor:
        parts = {
            "q": lambda: (q - self.centre) / self.radius,
            "goal": lambda: (goal - self.centre) / self.radius,
            "delta": lambda: (goal - q) / self.alpha,
        }
        rest = list(rest)
        layout = rest.pop(0) if self.takes_layout else None
        batch, m, n = q.shape[:-1], self.arms, self.joints
        tokens = [parts[f]().reshape(*batch, m, n) for f in self.features]
        tokens += [r.reshape(*batch, m, n) for r in rest]
        present, arms_here, centre = None, None, None
        if self.reads_cells:
            base, centre, arms_here = self._cell(layout)
            boxes_here = layout[..., self.box_rows, 3] > 0
            present = torch.cat([arms_here, boxes_here], dim=-1)
            tokens.append(base)
        else:
            tokens.append(self.base.expand(*batch, m, BASE_FEATURES))
        x = self.encoder(torch.cat(tokens, dim=-1))
        if self.obstacles:  # the boxes join the arms in every attention block
            x = torch.cat([x, self.box_encoder(self._boxes(tuple(batch), layout, centre))], dim=-2)
        for block in self.blocks:
            x = block(x, present)
        x = x[..., :m, :]  # the heads read the arm tokens
        if self.per_arm:  # (..., m, k n) -> (..., k, m n): k blocks over all the joints
            y = self.head(x).reshape(*batch, m, self.per_arm, n).transpose(-3, -2)
            return y.reshape(*batch, self.per_arm * m * n)
        if arms_here is None:
            return self.head(x.mean(dim=-2))
        weight = arms_here.to(x.dtype)[..., None]  # the mean over the arms that are there
        return self.head((x * weight).sum(-2) / weight.sum(-2).clamp(min=1.0))
