"""Batched rejection sampling of valid configurations and of start/goal queries, and the
random streams of a seed.

Every consumer of randomness that must not overlap another draws from its own stream of
the seed (:class:`Stream`, ``numpy.random.SeedSequence`` keyed by seed and stream), so for
instance an evaluation query set never reuses anything training draws.

Planning draws from one stream per query (:func:`query_keys`, :func:`keyed_normal`): a
counter-based generator keyed by the seed and the query's own start, goal and layout, so
that a query's noise and samples are the same whether it is planned alone, in any batch
or in any order.
"""

from __future__ import annotations

import hashlib
import math
from enum import IntEnum

import numba
import numpy as np
import torch

from mammrl.scene import Scene

__all__ = [
    "Stream",
    "keyed_draw",
    "keyed_normal",
    "query_keys",
    "row_key",
    "row_keys",
    "sample_queries",
    "sample_valid",
    "stream_generator",
]

_MAX_ROUNDS = 1000
_PATIENT = 100  # rounds of one candidate per row before drawing more (no shipped scene needs them)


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
    PLAN = 6  #: each planned query's own stream (:func:`query_keys`; ``PolicyPlanner``)
    SHIFT = 7  #: the phase shifts the plans do not know of (``python -m mammrl.bench moving``)
    VALID = 8  #: training's held-out queries, which pick its best checkpoint (``make_query_set``)
    VALID_LAYOUT = 9  #: the layouts (and phases) of those validation queries
    DEMO_LAYOUT = 10  #: the layouts (or cells) of the demonstrations' queries


def stream_generator(seed: int, stream: Stream, device: torch.device | str = "cpu") -> torch.Generator:
    """A torch generator for one of the independent random streams of ``seed``."""
    if stream not in list(Stream):
        raise ValueError(f"stream {stream!r} is unknown; expected one of {[s.name for s in Stream]}")
    state = np.random.SeedSequence([int(seed), int(stream)]).generate_state(2, dtype=np.uint32)
    return torch.Generator(device=device).manual_seed(int(state[0]) << 32 | int(state[1]))


def query_keys(
    seed: int, start: np.ndarray, goal: np.ndarray, obstacles: np.ndarray | None = None
) -> np.ndarray:
    """uint64 (B,): each query's own key of the planning stream of ``seed``, a hash of the
    seed and the query's float64 start, goal (B, dof) and layout (B, K, 9), if any; nothing
    of the other queries or of the query's position in the batch enters it."""
    start, goal = np.asarray(start, dtype=np.float64), np.asarray(goal, dtype=np.float64)
    if start.ndim != 2 or start.shape != goal.shape:
        raise ValueError(
            f"query_keys: start and goal must be (B, dof) alike, got {start.shape}, {goal.shape}"
        )
    lay = None if obstacles is None else np.asarray(obstacles, dtype=np.float64).reshape(len(start), -1)
    head = np.array([int(seed), int(Stream.PLAN)], dtype=np.int64).tobytes()
    keys = np.empty(len(start), dtype=np.uint64)
    for i in range(len(start)):
        h = hashlib.blake2b(head, digest_size=8)
        h.update(np.ascontiguousarray(start[i]).tobytes())
        h.update(np.ascontiguousarray(goal[i]).tobytes())
        if lay is not None:
            h.update(np.ascontiguousarray(lay[i]).tobytes())
        keys[i] = np.frombuffer(h.digest(), dtype=np.uint64)[0]
    return keys


def row_keys(keys: np.ndarray, index: int | np.ndarray) -> np.ndarray:
    """uint64: the independent sub-streams ``index`` (for instance a query's attempts) of
    ``keys``: :func:`row_key` elementwise (broadcast)."""
    k, i = np.broadcast_arrays(np.asarray(keys, dtype=np.uint64), np.asarray(index, dtype=np.uint64))
    out = np.empty(k.shape, dtype=np.uint64)
    _row_keys(np.ascontiguousarray(k).reshape(-1), np.ascontiguousarray(i).reshape(-1), out.reshape(-1))
    return out


def keyed_normal(keys: np.ndarray, counter: int | np.ndarray, dof: int) -> np.ndarray:
    """float64 (len(keys), dof) standard normal draws: draw ``counter`` (an int, or one per
    key) of each key's own stream. Counter-based (SplitMix64 mixing, Box-Muller): the same key
    and counter give the same numbers whatever else is drawn, before or beside them; element
    j of draw c is :func:`keyed_draw` (key, c, dof, j), which compiled code calls itself."""
    keys = np.ascontiguousarray(keys, dtype=np.uint64).reshape(-1)
    counters = np.broadcast_to(np.asarray(counter, dtype=np.int64).reshape(-1), keys.shape)
    out = np.empty((len(keys), dof))
    _keyed_normal(keys, np.ascontiguousarray(counters), dof, out)
    return out


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1, _M2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
_S11, _S27, _S30, _S31 = np.uint64(11), np.uint64(27), np.uint64(30), np.uint64(31)


@numba.njit(cache=True)
def _mix64(x):
    """SplitMix64's finaliser on a uint64 (wrapping arithmetic)."""
    x = x ^ (x >> _S30)
    x = x * _M1
    x = x ^ (x >> _S27)
    x = x * _M2
    return x ^ (x >> _S31)


@numba.njit(cache=True)
def row_key(key, index):
    """Sub-stream ``index`` of the stream ``key`` (uint64 each), which compiled code calls itself."""
    return _mix64(key ^ _mix64(np.uint64(index) * _GOLDEN + _GOLDEN))


@numba.njit(cache=True)
def _row_keys(keys, index, out):
    for n in range(keys.shape[0]):
        out[n] = row_key(keys[n], index[n])


@numba.njit(cache=True)
def keyed_draw(key, counter, dof, j):
    """Element j of draw ``counter`` of the stream ``key`` (uint64): a standard normal number."""
    c = np.uint64(counter) * np.uint64(dof) + np.uint64(j)
    base = _mix64(key ^ _mix64(c * np.uint64(2) * _GOLDEN + _GOLDEN))
    u1 = (np.float64(_mix64(base) >> _S11) + 1.0) * 2.0**-53  # (0, 1]
    u2 = np.float64(_mix64(base + _GOLDEN) >> _S11) * 2.0**-53  # [0, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@numba.njit(cache=True)
def _keyed_normal(keys, counters, dof, out):
    for i in range(keys.shape[0]):
        for j in range(dof):
            out[i, j] = keyed_draw(keys[i], counters[i], dof, j)


def sample_valid(
    scene: Scene,
    n: int,
    generator: torch.Generator | None = None,
    avoid: torch.Tensor | None = None,
    min_distance: float = 0.0,
    obstacles: torch.Tensor | None = None,
) -> torch.Tensor:
    """(n, dof) configurations uniform over the valid set (inside the limits, collision-free;
    among moving obstacles free of them wherever they are, ``Scene.rest_valid``).

    With ``avoid`` (n, dof), row i is also redrawn while within ``min_distance`` of avoid[i];
    with ``obstacles`` (n, K, 9), row i is valid in layout i (:mod:`mammrl.scene.layouts`).
    Rejection rounds are batched: the Python loop runs over rounds, not configurations.
    """
    out = torch.empty(n, scene.dof, dtype=scene.dtype, device=scene.device)
    need = torch.arange(n, device=scene.device)
    for rounds in range(_MAX_ROUNDS):
        if need.numel() == 0:
            return out
        # after _PATIENT rounds a row still drawing is in a cell of little free space: it
        # then draws more candidates a round (the first valid one of them is still uniform)
        reps = 1 if rounds < _PATIENT else min(2 ** ((rounds - _PATIENT) // 10 + 1), 1024)
        rows = need.repeat_interleave(reps)
        cand = scene.sample_uniform(rows.numel(), generator)
        own = None if obstacles is None else obstacles[rows]
        mask = None if own is None else scene.joint_mask(own)
        if mask is not None:  # the joints of a cell's empty arm slots rest mid-range
            cand = torch.where(mask, cand, (scene.joint_low + scene.joint_high) / 2)
        # among moving obstacles a start or goal is a pose the arms can rest at
        ok = scene.rest_valid(cand, own) if scene.has_motion else scene.is_valid(cand, own)
        if avoid is not None:
            ok &= torch.linalg.vector_norm(cand - avoid[rows], dim=-1) > min_distance
        if reps > 1:  # per row its first valid candidate
            ok = ok.reshape(-1, reps)
            first = torch.argmax(ok.to(torch.int8), dim=1)
            cand = cand.reshape(-1, reps, scene.dof)[torch.arange(len(need), device=need.device), first]
            ok = ok.any(1)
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
