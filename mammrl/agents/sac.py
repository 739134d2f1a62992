"""SAC with a state-value network (the paper's variant): V, a soft-updated target V, twin Q,
and the temperature beta. The V target uses the *current* Q networks (``delay_qvalue=False``),
as in Algorithm 1, line 27; Q regresses on r + gamma * V_target(s').

beta is fixed (the paper's) unless ``target_entropy`` is set: then it is learned, starting
from ``beta``, so that the policy's entropy tracks ``target_entropy`` nats per action
dimension (SAC's automatic temperature, Haarnoja et al. 2018). A fixed beta's entropy bonus
grows with the number of joints, while the step reward stays -1."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torchrl.objectives import SACLoss

from mammrl.agents.base import Algorithm
from mammrl.agents.networks import NetworkConfig, make_qvalue, make_stochastic_actor, make_value

__all__ = ["SAC", "SACConfig", "NoEntropySACLoss"]


@dataclass
class SACConfig:
    beta: float = 0.2  # entropy temperature: fixed, or the initial value when learned
    target_entropy: float | None = -1.0  # per action dimension; None: beta stays fixed
    gamma: float = 0.98
    tau: float = 0.005  # soft-update rate of the target V
    lr: float = 3e-4
    grad_clip: float | None = None

    def __post_init__(self):
        if not (self.beta >= 0 and 0 < self.gamma <= 1 and 0 < self.tau <= 1 and self.lr > 0):
            raise ValueError(
                f"invalid SAC config {self}: need beta >= 0, 0 < gamma <= 1, 0 < tau <= 1, lr > 0"
            )
        if self.target_entropy is not None and not (
            isinstance(self.target_entropy, int | float) and self.beta > 0
        ):
            raise ValueError(
                f"invalid SAC config {self}: target_entropy must be a number (nats per action "
                "dimension) or null, and a learned temperature needs an initial beta > 0"
            )


class NoEntropySACLoss(SACLoss):
    """SACLoss with beta = 0 exactly: alpha is a constant zero, so no loss has an entropy
    term and the alpha loss is zero.

    It overrides ``_alpha`` and ``_alpha_loss`` because TorchRL 0.15's public arguments
    cannot give an exact zero: alpha is ``exp(log(alpha_init))`` (``alpha_init=0`` fails on
    log(0), ``min_alpha``/``max_alpha`` only clamp to a positive bound), and the alpha loss
    ``-log_alpha * (log_prob + target_entropy)`` always runs (``target_entropy=None`` fails)."""

    @property
    def _alpha(self):
        return torch.zeros((), device=self.log_alpha.device)

    def _alpha_loss(self, log_prob: torch.Tensor) -> torch.Tensor:
        return torch.zeros_like(log_prob)


class SAC(Algorithm):
    name = "sac"

    def __init__(self, scene, alpha: float, action_spec, net: NetworkConfig, cfg: SACConfig):
        super().__init__(cfg.grad_clip)
        self.cfg = cfg
        learned = cfg.target_entropy is not None
        # a family's empty joints count as at the target entropy (MaskedTanhNormal)
        empty = -float(cfg.target_entropy) if learned else 0.0
        self.actor = make_stochastic_actor(scene, alpha, net, action_spec, empty_log_prob=empty)
        qvalue, value = make_qvalue(scene, alpha, net), make_value(scene, alpha, net)
        loss_cls = NoEntropySACLoss if cfg.beta == 0 else SACLoss
        loss = loss_cls(
            self.actor,
            qvalue,
            value_network=value,
            num_qvalue_nets=2,
            loss_function="l2",
            fixed_alpha=not learned,
            alpha_init=cfg.beta if cfg.beta > 0 else 1.0,
            target_entropy=float(cfg.target_entropy) * scene.dof if learned else "auto",
            delay_actor=False,
            delay_qvalue=False,
            delay_value=True,
            action_spec=action_spec,
        )
        self._setup_loss(loss, cfg.gamma, cfg.tau, cfg.lr, ["actor", "qvalue", "value"])
        self._networks = ["actor", "qvalue", "value"]
        if learned:
            self.optimizers["alpha"] = torch.optim.Adam([loss.log_alpha], lr=cfg.lr)
            self._networks.append("alpha")
        self.exploration_policy = self.actor

    def _losses(self, batch):
        """The three losses on a batch (what ``compile`` compiles, with their gradients)."""
        return self.loss_module(batch)

    def compile(self) -> None:
        # the losses only: the optimiser steps and the target update stay eager, where each
        # optimiser object and parameter shape would otherwise be a graph of its own
        self._losses = torch.compile(self._losses)

    def update(self, batch, actor: bool = True) -> dict[str, float]:
        out = self._losses(batch)
        if actor:
            self._step(
                out["loss_actor"] + out["loss_qvalue"] + out["loss_value"] + out["loss_alpha"], self._networks
            )
        else:  # the critics fit the actor as it is
            self._step(out["loss_qvalue"] + out["loss_value"], ["qvalue", "value"])
        self.target_updater.step()
        self.num_updates += 1
        out = out.detach()
        return {
            "loss/actor": out["loss_actor"].item(),
            "loss/qvalue": out["loss_qvalue"].item(),
            "loss/value": out["loss_value"].item(),
            "train/entropy": out["entropy"].item(),
            "train/alpha": float(out["alpha"]),
        }
