"""Training: the one loop SAC, entropy-free SAC and TD3 share, its config and run logging."""

from mammrl.training.loop import train

__all__ = ["train"]
