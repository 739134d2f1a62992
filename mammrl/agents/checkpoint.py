"""Checkpoints: written atomically (temp file + rename), read with clear errors.

A checkpoint is one ``torch.save`` dict: ``format``, ``version``, the resolved ``config``,
the algorithm's state (networks, optimisers, update count), the loop's ``counters`` and
the ``rng`` states. The replay buffer, which can be large, goes to its own file beside it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

__all__ = ["CheckpointError", "load_checkpoint", "save_atomic", "save_checkpoint"]

FORMAT, VERSION = "mammrl-checkpoint", 1
_REQUIRED = ("format", "version", "config", "algorithm", "counters")


class CheckpointError(RuntimeError):
    """A checkpoint file is missing, corrupted, or does not match what it is loaded into."""


def save_atomic(obj: Any, path: Path) -> Path:
    """torch.save to ``path`` so that a crash mid-write leaves any previous file intact."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def save_checkpoint(path: Path, config: dict, algorithm: dict, counters: dict, rng: dict) -> Path:
    state = {
        "format": FORMAT,
        "version": VERSION,
        "config": config,
        "algorithm": algorithm,
        "counters": counters,
        "rng": rng,
    }
    return save_atomic(state, path)


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict:
    """Read a checkpoint; raise :class:`CheckpointError` naming the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    try:
        state = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unpickling failure means a bad file
        raise CheckpointError(
            f"checkpoint {path} is corrupted or not a checkpoint ({type(e).__name__}: {e})"
        ) from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} is not a mammrl checkpoint (no format tag {FORMAT!r})")
    missing = [k for k in _REQUIRED if k not in state]
    if missing:
        raise CheckpointError(f"checkpoint {path} is incomplete: missing {missing}")
    if state["version"] != VERSION:
        raise CheckpointError(f"checkpoint {path} has format version {state['version']}, expected {VERSION}")
    return state
