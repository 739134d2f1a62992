"""Goal-conditioned networks: pi(a | q || q_goal), Q(q || q_goal, a), V(q || q_goal).

Every network reads the raw keys ``observation`` and ``desired_goal`` (and ``action`` for Q)
and builds its input itself, so that HER can relabel ``desired_goal`` in the replay buffer
without anything downstream going stale. Inputs are scaled to about [-1, 1] with the
scene's joint limits; ``features`` chooses the input: ``[q, goal]`` is the paper's 12-D
input, ``delta`` adds ``(goal - q) / alpha`` (the move left, in steps).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, ProbabilisticActor, TanhModule, TanhNormal, ValueOperator

__all__ = [
    "GoalInput",
    "NetworkConfig",
    "make_deterministic_actor",
    "make_qvalue",
    "make_stochastic_actor",
    "make_value",
]

FEATURES = ("q", "goal", "delta")
ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "silu": nn.SiLU}


@dataclass
class NetworkConfig:
    actor: list[int] = field(default_factory=lambda: [256, 256, 256])
    critic: list[int] = field(default_factory=lambda: [256, 256, 256])
    activation: str = "relu"
    features: list[str] = field(default_factory=lambda: ["q", "goal", "delta"])

    def __post_init__(self):
        bad = [f for f in self.features if f not in FEATURES]
        if bad or not self.features:
            raise ValueError(
                f"network.features {list(self.features)} is invalid; "
                f"expected a non-empty subset of {list(FEATURES)}"
            )
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"network.activation {self.activation!r} is unknown; expected one of {list(ACTIVATIONS)}"
            )
        for name in ("actor", "critic"):
            sizes = list(getattr(self, name))
            if not sizes or not all(isinstance(s, int) and s > 0 for s in sizes):
                raise ValueError(
                    f"network.{name} {sizes} is invalid; expected a non-empty list of positive integers"
                )


class GoalInput(nn.Module):
    """Builds the network input from q, q_goal (and an action): scaled, concatenated."""

    def __init__(
        self, low: torch.Tensor, high: torch.Tensor, alpha: float, features: list[str], body: nn.Module
    ):
        super().__init__()
        self.register_buffer("centre", (low + high) / 2)
        self.register_buffer("radius", (high - low) / 2)
        self.alpha, self.features, self.body = float(alpha), list(features), body

    @staticmethod
    def in_features(dof: int, features: list[str]) -> int:
        return dof * len(features)

    def forward(self, q: torch.Tensor, goal: torch.Tensor, *rest: torch.Tensor) -> torch.Tensor:
        parts = {
            "q": lambda: (q - self.centre) / self.radius,
            "goal": lambda: (goal - self.centre) / self.radius,
            "delta": lambda: (goal - q) / self.alpha,
        }
        x = torch.cat([parts[f]() for f in self.features] + list(rest), dim=-1)
        return self.body(x)


def _mlp(in_features: int, out_features: int, cells: list[int], activation: str) -> MLP:
    return MLP(
        in_features=in_features,
        out_features=out_features,
        num_cells=list(cells),
        activation_class=ACTIVATIONS[activation],
    )


def _goal_net(
    scene, alpha, cfg: NetworkConfig, cells, extra_in: int, out: int, head: nn.Module | None = None
) -> GoalInput:
    n_in = GoalInput.in_features(scene.dof, cfg.features) + extra_in
    body = _mlp(n_in, out, cells, cfg.activation)
    return GoalInput(
        scene.joint_low,
        scene.joint_high,
        alpha,
        cfg.features,
        body if head is None else nn.Sequential(body, head),
    )


def make_stochastic_actor(
    scene, alpha: float, cfg: NetworkConfig, action_spec: Bounded
) -> ProbabilisticActor:
    """SAC's actor: a tanh-squashed Gaussian; its deterministic action is tanh(mean)."""
    head = NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=1e-4)
    net = _goal_net(scene, alpha, cfg, cfg.actor, 0, 2 * scene.dof, head)
    module = TensorDictModule(net, in_keys=["observation", "desired_goal"], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low[..., :], "high": action_spec.space.high[..., :]},
        return_log_prob=False,
        default_interaction_type="random",
    )


def make_deterministic_actor(
    scene, alpha: float, cfg: NetworkConfig, action_spec: Bounded
) -> TensorDictSequential:
    """TD3's actor: an MLP squashed by tanh into the action box."""
    body = TensorDictModule(
        _goal_net(scene, alpha, cfg, cfg.actor, 0, scene.dof),
        in_keys=["observation", "desired_goal"],
        out_keys=["param"],
    )
    squash = TanhModule(in_keys=["param"], out_keys=["action"], spec=action_spec)
    return TensorDictSequential(body, squash)


def make_qvalue(scene, alpha: float, cfg: NetworkConfig) -> ValueOperator:
    return ValueOperator(
        _goal_net(scene, alpha, cfg, cfg.critic, scene.dof, 1),
        in_keys=["observation", "desired_goal", "action"],
    )


def make_value(scene, alpha: float, cfg: NetworkConfig) -> ValueOperator:
    return ValueOperator(
        _goal_net(scene, alpha, cfg, cfg.critic, 0, 1),
        in_keys=["observation", "desired_goal"],
        out_keys=["state_value"],
    )
