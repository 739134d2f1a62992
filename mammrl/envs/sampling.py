"""Batched rejection sampling of valid configurations and of start/goal queries, and the
random streams of a seed.

Every consumer of randomness that must not overlap another draws from its own stream of
the seed (:class:`Stream`, ``numpy.random.SeedSequence`` keyed by seed and stream), so for
instance an evaluation query set never reuses anything training draws.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
import torch

from mammrl.scene import Scene

__all__ = ["Stream", "sample_queries", "sample_valid", "stream_generator"]

_MAX_ROUNDS = 1000


class Stream(IntEnum):
    """The independent random streams of one seed; every stream id of the project is here.

    The values are part of what a seed means: changing one changes every draw of that
    stream for every seed (and so the runs, query sets and roadmaps it reproduces).
    """

    TRAIN = 0  #: the training environment's resets and transition noise (``MAMEnv``)
    EVAL = 1  #: held-out query sets (``make_query_set``)
    HER = 2  #: HER's choice of relabelled goals (the training loop)
    PRM = 3  #: PRM roadmap samples (``PRMPlanner``; its ``seed`` parameter is the seed)
    DEMO = 4  #: the queries of the demonstrations written into the replay (``mammrl.training.demos``)
    LAYOUT = 5  #: the layouts of held-out query sets (``make_query_set``; training's come from TRAIN)


def stream_generator(seed: int, stream: Stream, device: torch.device | str = "cpu") -> torch.Generator:
    """A torch generator for one of the independent random streams of ``seed``."""
    if stream not in list(Stream):
        raise ValueError(f"stream {stream!r} is unknown; expected one of {[s.name for s in Stream]}")
    state = np.random.SeedSequence([int(seed), int(stream)]).generate_state(2, dtype=np.uint32)
    return torch.Generator(device=device).manual_seed(int(state[0]) << 32 | int(state[1]))


def sample_valid(
    scene: Scene,
    n: int,
    generator: torch.Generator | None = None,
    avoid: torch.Tensor | None = None,
    min_distance: float = 0.0,
    obstacles: torch.Tensor | None = None,
) -> torch.Tensor:
    """(n, dof) configurations uniform over the valid set (inside the limits, collision-free).

    With ``avoid`` (n, dof), row i is also redrawn while within ``min_distance`` of avoid[i];
    with ``obstacles`` (n, K, 9), row i is valid in layout i (:mod:`mammrl.scene.layouts`).
    Rejection rounds are batched: the Python loop runs over rounds, not configurations.
    """
    out = torch.empty(n, scene.dof, dtype=scene.dtype, device=scene.device)
    need = torch.arange(n, device=scene.device)
    for _ in range(_MAX_ROUNDS):
        if need.numel() == 0:
            return out
        cand = scene.sample_uniform(need.numel(), generator)
        ok = scene.is_valid(cand, None if obstacles is None else obstacles[need])
        if avoid is not None:
            ok &= torch.linalg.vector_norm(cand - avoid[need], dim=-1) > min_distance
        out[need[ok]] = cand[ok]
        need = need[~ok]
    raise RuntimeError(
        f"scene {scene.name!r}: {need.numel()} of {n} configurations still invalid after {_MAX_ROUNDS} "
        "rejection rounds; is almost all of the joint space in collision?"
    )


def sample_queries(
    scene: Scene,
    n: int,
    generator: torch.Generator | None,
    min_distance: float,
    obstacles: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """n (start, goal) pairs: both valid (in layout i for row i, with ``obstacles``), the goal
    farther than ``min_distance`` from the start."""
    start = sample_valid(scene, n, generator, obstacles=obstacles)
    goal = sample_valid(scene, n, generator, avoid=start, min_distance=min_distance, obstacles=obstacles)
    return start, goal
