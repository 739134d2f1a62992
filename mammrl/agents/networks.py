"""Goal-conditioned networks: pi(a | q || q_goal), Q(q || q_goal, a), V(q || q_goal).

Every network reads the raw keys ``observation`` and ``desired_goal`` (and ``action`` for Q)
and builds its input itself, so that HER can relabel ``desired_goal`` in the replay buffer
without anything downstream going stale. Inputs are scaled to about [-1, 1] with the
scene's joint limits; ``features`` chooses the input: ``[q, goal]`` is the paper's 12-D
input, ``delta`` adds ``(goal - q) / alpha`` (the move left, in steps).

On a scene with randomised obstacles every network also reads ``obstacles`` (the episode's
layout, (K, 9) per row, :mod:`mammrl.scene.layouts`) and appends its drawn parameters, each
scaled to [-1, 1] by its range: one policy for every layout of the distribution. Among
moving obstacles the layout is where they are now, and the networks also read their
``obstacle_velocity`` along the axes they move on, over their speed bound: pose and velocity
give where a periodic obstacle goes next.

``arch`` chooses the body: ``mlp`` (the paper's, on the concatenated m·n joints) or ``arms``
(:mod:`mammrl.agents.arm_attention`: one encoder shared by the arms, attention across them;
``actor``/``critic`` are then the encoder's hidden sizes; ``obstacle_tokens`` adds the cell's
boxes as tokens, fixed ones and a layout's alike).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, ProbabilisticActor, TanhModule, TanhNormal, ValueOperator

from mammrl.scene.layouts import LayoutSpace

__all__ = [
    "SCENE_BUFFERS",
    "GoalInput",
    "NetworkConfig",
    "input_keys",
    "linear_relu_layers",
    "make_deterministic_actor",
    "make_qvalue",
    "make_stochastic_actor",
    "MaskedTanhNormal",
    "make_value",
]

FEATURES = ("q", "goal", "delta")
ARCHS = ("mlp", "arms")
ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "silu": nn.SiLU}


@dataclass
class NetworkConfig:
    actor: list[int] = field(default_factory=lambda: [256, 256])
    critic: list[int] = field(default_factory=lambda: [256, 256])
    activation: str = "relu"
    features: list[str] = field(default_factory=lambda: ["q", "goal", "delta"])
    arch: str = "mlp"  # mlp | arms
    arm_embed: int = 128  # arms: token width
    attention_layers: int = 2  # arms: self-attention blocks across the arms
    attention_heads: int = 4
    obstacle_tokens: bool = False  # arms: the cell's boxes as tokens too (mammrl.agents.arm_attention)

    def __post_init__(self):
        if self.arch not in ARCHS:
            raise ValueError(f"network.arch {self.arch!r} is unknown; expected one of {list(ARCHS)}")
        if not isinstance(self.obstacle_tokens, bool):
            raise ValueError(
                f"network.obstacle_tokens={self.obstacle_tokens!r} is invalid; expected true or false"
            )
        if self.obstacle_tokens and self.arch != "arms":
            raise ValueError(
                "network.obstacle_tokens=true needs network.arch=arms (the MLP reads a layout as numbers)"
            )
        for name in ("arm_embed", "attention_layers", "attention_heads"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= (0 if name == "attention_layers" else 1)):
                raise ValueError(f"network.{name}={value!r} is invalid; expected a positive integer")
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


#: Buffers the networks keep of their scene (:class:`GoalInput`'s and
#: :class:`~mammrl.agents.arm_attention.ArmAttentionNet`'s: base poses, joint-range centre and
#: radius, the drawn layout's parameters and ranges, the moving obstacles' speed bounds, the
#: cell's centre, its fixed boxes and which layout rows are boxes): rebuilt
#: for the scene a network is used on, never carried over from another scene.
SCENE_BUFFERS = (
    "base",
    "centre",
    "radius",
    "layout_index",
    "layout_centre",
    "layout_radius",
    "velocity_index",
    "velocity_scale",
    "cell_centre",
    "fixed_boxes",
    "box_rows",
)


class GoalInput(nn.Module):
    """Builds the network input from q, q_goal (then, with ``layouts``, the layout, and an
    action): scaled, concatenated."""

    def __init__(
        self,
        low: torch.Tensor,
        high: torch.Tensor,
        alpha: float,
        features: list[str],
        body: nn.Module,
        layouts: LayoutSpace | None = None,
    ):
        super().__init__()
        self.register_buffer("centre", (low + high) / 2)
        self.register_buffer("radius", (high - low) / 2)
        self.alpha, self.features, self.body = float(alpha), list(features), body
        self.takes_layout = layouts is not None
        if layouts is not None:  # the drawn parameters of the flattened (K * 9) layout
            free = torch.from_numpy(layouts.free.reshape(-1))
            low_l = torch.from_numpy(layouts.low.reshape(-1))[free].to(low.dtype)
            high_l = torch.from_numpy(layouts.high.reshape(-1))[free].to(low.dtype)
            self.register_buffer("layout_index", torch.nonzero(free).flatten())
            self.register_buffer("layout_centre", (low_l + high_l) / 2)
            self.register_buffer("layout_radius", (high_l - low_l) / 2)
        #: moving obstacles: their velocities along the axes they move on, over their speed bound
        self.takes_velocity = layouts is not None and bool(layouts.moving)
        if self.takes_velocity:
            index, scale = _velocity_features(layouts)
            self.register_buffer("velocity_index", index)
            self.register_buffer("velocity_scale", scale.to(low.dtype))

    @staticmethod
    def in_features(dof: int, features: list[str], layouts: LayoutSpace | None = None) -> int:
        if layouts is None:
            return dof * len(features)
        moving = len(_velocity_features(layouts)[0]) if layouts.moving else 0
        return dof * len(features) + layouts.num_features + moving

    def inputs(self, q: torch.Tensor, goal: torch.Tensor, *rest: torch.Tensor) -> torch.Tensor:
        """The body's input: the features of (q, goal), the layout's (``rest[0]``, when the
        network takes one), then the rest, concatenated."""
        parts = {
            "q": lambda: (q - self.centre) / self.radius,
            "goal": lambda: (goal - self.centre) / self.radius,
            "delta": lambda: (goal - q) / self.alpha,
        }
        extra = list(rest)
        if self.takes_layout:
            layout = extra.pop(0).flatten(-2)[..., self.layout_index]
            world = [(layout.to(q.dtype) - self.layout_centre) / self.layout_radius]
            if self.takes_velocity:
                velocity = extra.pop(0).flatten(-2)[..., self.velocity_index]
                world.append(velocity.to(q.dtype) / self.velocity_scale)
            extra[0:0] = world
        return torch.cat([parts[f]() for f in self.features] + extra, dim=-1)

    def forward(self, q: torch.Tensor, goal: torch.Tensor, *rest: torch.Tensor) -> torch.Tensor:
        return self.body(self.inputs(q, goal, *rest))


def _mlp(in_features: int, out_features: int, cells: list[int], activation: str) -> MLP:
    return MLP(
        in_features=in_features,
        out_features=out_features,
        num_cells=list(cells),
        activation_class=ACTIVATIONS[activation],
    )


def linear_relu_layers(module: nn.Module) -> list[nn.Linear] | None:
    """The Linear layers of a torchrl MLP of Linear layers with ReLU between them (what the
    compiled planner computes), in order; None for any other module."""
    if not isinstance(module, MLP):
        return None
    layers = list(module)
    linear, relu = layers[0::2], layers[1::2]
    if not (
        linear
        and all(isinstance(m, nn.Linear) for m in linear)
        and all(isinstance(m, nn.ReLU) for m in relu)
        and len(relu) == len(linear) - 1
    ):
        return None
    return linear


def _goal_net(
    scene, alpha, cfg: NetworkConfig, cells, extra_in: int, out: int, head: nn.Module | None = None
) -> nn.Module:
    """The body for ``out`` outputs from (q, goal[, extra_in action numbers]); an actor's
    ``out`` is a multiple of the dof (its per-joint outputs), a critic's is 1."""
    if scene.cells is not None and cfg.arch != "arms":
        raise ValueError(
            f"scene {scene.name!r} is a family of cells of 2 to {scene.cells.num_arms} arms: it needs "
            "network.arch=arms with network.obstacle_tokens=true (the MLP has one input per joint of "
            "one cell)"
        )
    if cfg.arch == "arms":
        from mammrl.agents.arm_attention import ArmAttentionNet

        per_arm = out // scene.dof if out % scene.dof == 0 and out >= scene.dof else 0
        body = ArmAttentionNet(
            scene,
            alpha,
            cfg.features,
            cells,
            cfg.arm_embed,
            cfg.attention_layers,
            cfg.attention_heads,
            ACTIVATIONS[cfg.activation],
            action_in=extra_in > 0,
            per_arm=per_arm,
            pooled_out=0 if per_arm else out,
            obstacles=cfg.obstacle_tokens,
        )
        return body if head is None else _Then(body, head)
    n_in = GoalInput.in_features(scene.dof, cfg.features, scene.layouts) + extra_in
    body = _mlp(n_in, out, cells, cfg.activation)
    return GoalInput(
        scene.joint_low,
        scene.joint_high,
        alpha,
        cfg.features,
        body if head is None else nn.Sequential(body, head),
        scene.layouts,
    )


def input_keys(scene) -> list[str]:
    """The keys a network reads besides the action: q, the goal, the layout if the scene draws
    one, and the obstacles' velocities if some move."""
    keys = ["observation", "desired_goal"]
    if scene.layouts is not None:
        keys.append("obstacles")
        if scene.layouts.moving:
            keys.append("obstacle_velocity")
    return keys


def _velocity_features(layouts: LayoutSpace) -> tuple[torch.Tensor, torch.Tensor]:
    """Where the moving rows' velocity components are in a flattened (K * 3) velocity, those
    along which the row's centre moves, and each one's scale (the row's speed bound)."""
    index, scale = [], []
    for row in layouts.moving:
        bound = layouts.motions[row].max_speed(tuple(layouts.nominal[row, 0:3]))
        for axis in range(3):
            if layouts.free[row, axis]:
                index.append(3 * row + axis)
                scale.append(bound)
    return torch.tensor(index, dtype=torch.long), torch.tensor(scale, dtype=torch.float64)


class _Then(nn.Module):
    """``head(body(*inputs))``: a head after a body that takes several inputs."""

    def __init__(self, body: nn.Module, head: nn.Module):
        super().__init__()
        self.body, self.head = body, head

    def forward(self, *inputs: torch.Tensor):
        return self.head(self.body(*inputs))


class MaskedTanhNormal(TanhNormal):
    """A TanhNormal whose log-density counts a family's present joints only.

    The MDP holds an empty arm slot's joints still (``Scene.joint_mask``), so their density
    says nothing about the policy; summed in, their entropy would stand in for the present
    joints' against the temperature's target. Each joint with ``mask`` False adds ``fill``
    instead: SAC passes minus the target entropy per joint, so an empty joint sits exactly at
    the target, and the temperature tracks ``target_entropy`` per *present* joint, whatever
    the cell's arm count."""

    def __init__(self, loc, scale, rows, mask_of, low=-1.0, high=1.0, fill: float = 0.0):
        """``mask_of(rows)``: the bool (..., dof) present joints of the cells ``rows``."""
        super().__init__(loc, scale, low=low, high=high, event_dims=0)  # one density per joint
        self.mask, self.fill = mask_of(rows), fill

    def _total(self, log_prob: torch.Tensor) -> torch.Tensor:
        return torch.where(self.mask, log_prob, torch.full_like(log_prob, self.fill)).sum(-1)

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        return self._total(super().log_prob(value))

    def rsample_and_log_prob(self, sample_shape=()):
        sample, log_prob = super().rsample_and_log_prob(sample_shape)
        return sample, self._total(log_prob)

    def sample_and_log_prob(self, sample_shape=()):
        sample, log_prob = super().sample_and_log_prob(sample_shape)
        return sample, self._total(log_prob)


def make_stochastic_actor(
    scene, alpha: float, cfg: NetworkConfig, action_spec: Bounded, empty_log_prob: float = 0.0
) -> ProbabilisticActor:
    """SAC's actor: a tanh-squashed Gaussian; its deterministic action is tanh(mean). On a
    family's template the density is a :class:`MaskedTanhNormal` over each cell's present
    joints, an empty joint counting ``empty_log_prob``."""
    head = NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=1e-4)
    net = _goal_net(scene, alpha, cfg, cfg.actor, 0, 2 * scene.dof, head)
    module = TensorDictModule(net, in_keys=input_keys(scene), out_keys=["loc", "scale"])
    bounds = {"low": action_spec.space.low[..., :], "high": action_spec.space.high[..., :]}
    if scene.cells is None:
        dist, in_keys, kwargs = TanhNormal, ["loc", "scale"], bounds
    else:  # the same modules (and weights) as on one cell: only the density reads the cells
        dist, in_keys = MaskedTanhNormal, {"loc": "loc", "scale": "scale", "rows": "obstacles"}
        kwargs = {**bounds, "mask_of": scene.cells.joint_mask, "fill": float(empty_log_prob)}
    return ProbabilisticActor(
        module,
        in_keys=in_keys,
        spec=action_spec,
        distribution_class=dist,
        distribution_kwargs=kwargs,
        return_log_prob=False,
        default_interaction_type="random",
    )


def make_deterministic_actor(
    scene, alpha: float, cfg: NetworkConfig, action_spec: Bounded
) -> TensorDictSequential:
    """TD3's actor: an MLP squashed by tanh into the action box."""
    body = TensorDictModule(
        _goal_net(scene, alpha, cfg, cfg.actor, 0, scene.dof),
        in_keys=input_keys(scene),
        out_keys=["param"],
    )
    squash = TanhModule(in_keys=["param"], out_keys=["action"], spec=action_spec)
    return TensorDictSequential(body, squash)


def make_qvalue(scene, alpha: float, cfg: NetworkConfig) -> ValueOperator:
    return ValueOperator(
        _goal_net(scene, alpha, cfg, cfg.critic, scene.dof, 1),
        in_keys=[*input_keys(scene), "action"],
    )


def make_value(scene, alpha: float, cfg: NetworkConfig) -> ValueOperator:
    return ValueOperator(
        _goal_net(scene, alpha, cfg, cfg.critic, 0, 1),
        in_keys=input_keys(scene),
        out_keys=["state_value"],
    )
