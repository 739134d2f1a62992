"""Entropy-free SAC: the paper's ablation with beta = 0 exactly (same networks and loop)."""

from __future__ import annotations

from dataclasses import dataclass

from mammrl.agents.sac import SAC, SACConfig

__all__ = ["SACNoEntropy", "SACNoEntropyConfig"]


@dataclass
class SACNoEntropyConfig(SACConfig):
    beta: float = 0.0
    target_entropy: float | None = None  # no temperature to learn

    def __post_init__(self):
        super().__post_init__()
        if self.beta != 0 or self.target_entropy is not None:
            raise ValueError(
                f"sac_no_entropy has beta = 0 by definition (and no target_entropy), got beta={self.beta}, "
                f"target_entropy={self.target_entropy}; use algo=sac"
            )


class SACNoEntropy(SAC):
    name = "sac_no_entropy"
