"""Batched rejection sampling of valid configurations and of start/goal queries.

Random streams: training draws (the environment's resets) and evaluation query sets come
from different, independent streams of the same seed (``numpy.random.SeedSequence``
with distinct keys), so an evaluation set never reuses anything training draws.
"""

from __future__ import annotations

import numpy as np
import torch

from mammrl.scene import Scene

__all__ = ["TRAIN_STREAM", "EVAL_STREAM", "sample_queries", "sample_valid", "stream_generator"]

TRAIN_STREAM, EVAL_STREAM = 0, 1
_MAX_ROUNDS = 1000


def stream_generator(seed: int, stream: int, device: torch.device | str = "cpu") -> torch.Generator:
    """A torch generator for one of the independent random streams of ``seed``."""
    state = np.random.SeedSequence([int(seed), int(stream)]).generate_state(2, dtype=np.uint32)
    return torch.Generator(device=device).manual_seed(int(state[0]) << 32 | int(state[1]))


def sample_valid(
    scene: Scene,
    n: int,
    generator: torch.Generator | None = None,
    avoid: torch.Tensor | None = None,
    min_distance: float = 0.0,
) -> torch.Tensor:
    """(n, dof) configurations uniform over the valid set (inside the limits, collision-free).

    With ``avoid`` (n, dof), row i is also redrawn while within ``min_distance`` of avoid[i].
    Rejection rounds are batched: the Python loop runs over rounds, not configurations.
    """
    out = torch.empty(n, scene.dof, dtype=scene.dtype, device=scene.device)
    need = torch.arange(n, device=scene.device)
    for _ in range(_MAX_ROUNDS):
        if need.numel() == 0:
            return out
        cand = scene.sample_uniform(need.numel(), generator)
        ok = scene.is_valid(cand)
        if avoid is not None:
            ok &= torch.linalg.vector_norm(cand - avoid[need], dim=-1) > min_distance
        out[need[ok]] = cand[ok]
        need = need[~ok]
    raise RuntimeError(
        f"scene {scene.name!r}: {need.numel()} of {n} configurations still invalid after {_MAX_ROUNDS} "
        "rejection rounds; is almost all of the joint space in collision?"
    )


def sample_queries(
    scene: Scene, n: int, generator: torch.Generator | None, min_distance: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """n (start, goal) pairs: both valid, the goal farther than ``min_distance`` from the start."""
    start = sample_valid(scene, n, generator)
    goal = sample_valid(scene, n, generator, avoid=start, min_distance=min_distance)
    return start, goal
