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
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

__all__ = ["ArmAttentionNet", "arm_layout"]

BASE_FEATURES = 9  # base position (3) and the first two columns of its rotation (6)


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

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (..., m, d)
        *batch, m, d = x.shape
        q, k, v = self.qkv(self.norm1(x)).reshape(*batch, m, 3, self.heads, d // self.heads).unbind(-3)
        q, k, v = (t.transpose(-3, -2) for t in (q, k, v))  # (..., heads, m, d / heads)
        w = torch.softmax(q @ k.transpose(-1, -2) / math.sqrt(d // self.heads), dim=-1)
        x = x + self.out((w @ v).transpose(-3, -2).reshape(*batch, m, d))
        return x + self.ff(self.norm2(x))


class ArmAttentionNet(nn.Module):
    """``forward(q, goal[, action]) -> (..., out)``; ``per_arm`` outputs are laid out as
    ``per_arm`` blocks of dof numbers in joint order (e.g. [loc, scale] of the actor)."""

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
    ):
        super().__init__()
        from torchrl.modules import MLP

        self.arms, self.joints, base = arm_layout(scene)
        # the scene's own numbers, not weights: kept out of the state dict, so that the
        # weights of one arm count load into a network for another
        self.register_buffer("base", base, persistent=False)
        self.register_buffer("centre", (scene.joint_low + scene.joint_high) / 2, persistent=False)
        self.register_buffer("radius", (scene.joint_high - scene.joint_low) / 2, persistent=False)
        self.alpha, self.features, self.per_arm = float(alpha), list(features), per_arm
        n_in = self.joints * (len(features) + int(action_in)) + BASE_FEATURES
        self.encoder = MLP(
            in_features=n_in, out_features=embed, num_cells=list(encoder_cells), activation_class=activation
        )
        self.blocks = nn.ModuleList(_Attention(embed, heads, activation) for _ in range(layers))
        if per_arm:
            self.head = nn.Linear(embed, per_arm * self.joints)
        else:
            self.head = MLP(
                in_features=embed, out_features=pooled_out, num_cells=[embed], activation_class=activation
            )

    def rebind(self, scene) -> ArmAttentionNet:
        """The same weights for another scene's arms (any number, same joints per arm); for a
        bare network, not one a loss module has taken its parameters from."""
        arms, joints, base = arm_layout(scene)
        if joints != self.joints:
            raise ValueError(
                f"these weights are for arms of {self.joints} joints, scene {scene.name!r} has {joints}"
            )
        self.arms, self.base = arms, base.to(self.base)
        self.centre = ((scene.joint_low + scene.joint_high) / 2).to(self.centre)
        self.radius = ((scene.joint_high - scene.joint_low) / 2).to(self.radius)
        return self

    def forward(self, q: torch.Tensor, goal: torch.Tensor, *rest: torch.Tensor) -> torch.Tensor:
        parts = {
            "q": lambda: (q - self.centre) / self.radius,
            "goal": lambda: (goal - self.centre) / self.radius,
            "delta": lambda: (goal - q) / self.alpha,
        }
        batch, m, n = q.shape[:-1], self.arms, self.joints
        tokens = [parts[f]().reshape(*batch, m, n) for f in self.features]
        tokens += [r.reshape(*batch, m, n) for r in rest]
        tokens.append(self.base.expand(*batch, m, BASE_FEATURES))
        x = self.encoder(torch.cat(tokens, dim=-1))
        for block in self.blocks:
            x = block(x)
        if self.per_arm:  # (..., m, k n) -> (..., k, m n): k blocks over all the joints
            y = self.head(x).reshape(*batch, m, self.per_arm, n).transpose(-3, -2)
            return y.reshape(*batch, self.per_arm * m * n)
        return self.head(x.mean(dim=-2))
