"""Training: the one loop SAC, entropy-free SAC and TD3 share, checkpoints and run logging."""

from mammrl.training.checkpoint import CheckpointError, load_checkpoint
from mammrl.training.loop import train

__all__ = ["CheckpointError", "load_checkpoint", "train"]
