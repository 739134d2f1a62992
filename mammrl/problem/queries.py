"""Fixed query sets: (start, goal) pairs for evaluation, saved as ``.npz``.

File format: arrays ``start`` and ``goal``, float64, shape (B, dof); on a scene with
randomised obstacles optionally ``obstacles``, float64 (B, K, 9), each query's layout
(:mod:`mammrl.scene.layouts`); optional scalars ``seed`` and ``scene`` (the scene's name)
record where the set came from.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mammrl.problem.sampling import Stream, sample_queries, stream_generator
from mammrl.scene import Scene
from mammrl.validation import as_array, as_batch

__all__ = ["PlanInputs", "QuerySet", "check_plan_inputs", "check_queries", "make_query_set"]


def _rows(mask: torch.Tensor) -> list[int]:
    return torch.nonzero(mask).flatten()[:10].tolist()


def check_queries(
    scene: Scene,
    start: Any,
    goal: Any,
    min_distance: float = 0.0,
    source: str = "queries",
    obstacles: torch.Tensor | None = None,
):
    """Validate (start, goal) batches against the scene (row i against layout ``obstacles[i]``,
    a checked (B, K, 9) tensor, if given); return them as (B, dof) tensors.

    Raises ``ValueError`` naming the offending rows for a shape mismatch, a configuration
    outside the limits or in collision, or a goal within ``min_distance`` of its start.
    """
    s, _ = as_batch(start, scene.dof, name=f"{source}: start", device=scene.device, dtype=scene.dtype)
    g, _ = as_batch(goal, scene.dof, name=f"{source}: goal", device=scene.device, dtype=scene.dtype)
    _check_rows(scene, s, g, source, obstacles)
    if min_distance > 0:
        close = torch.linalg.vector_norm(s - g, dim=-1) <= min_distance
        if close.any():
            raise ValueError(
                f"{source}: goal rows {_rows(close)} are within {min_distance:.4g} rad of their start "
                "(already solved at reset)"
            )
    return s, g


def _check_rows(scene: Scene, s: Any, g: Any, source: str, obstacles: torch.Tensor | None):
    """(B, dof) starts and goals, tensors in the scene's dtype or float64 arrays: alike, at least
    one, inside the limits and free (each in its layout): one validity check, then, if it fails,
    which rows and why."""
    if s.shape != g.shape:
        raise ValueError(
            f"{source}: start and goal must have the same shape, got {tuple(s.shape)} and {tuple(g.shape)}"
        )
    if s.shape[0] == 0:
        raise ValueError(
            f"{source}: no queries (start and goal of shape {tuple(s.shape)}); expected at least one"
        )
    if obstacles is not None and len(obstacles) != len(s):
        raise ValueError(f"{source}: expected {len(s)} layouts (one per query), got {len(obstacles)}")
    both = None if obstacles is None else torch.cat([obstacles, obstacles])
    both_q = np.concatenate([s, g]) if isinstance(s, np.ndarray) else torch.cat([s, g])
    if not scene.all_valid(both_q, both):  # one check; then which rows, and why
        for name, q in (("start", s), ("goal", g)):
            outside = ~scene.within_limits(q)
            if outside.any():
                rows = _rows(outside)
                raise ValueError(
                    f"{source}: {name} rows {rows} are outside the joint limits (strict) "
                    f"[{scene.joint_low.tolist()}, {scene.joint_high.tolist()}]; first: {q[rows[0]].tolist()}"
                )
            hit = ~scene.is_valid(q, obstacles)  # inside the limits by now: in collision
            if hit.any():
                rows = _rows(hit)
                own = None if obstacles is None else obstacles[rows[0]]
                pairs = scene.colliding_pairs(q[rows[0]], own)[0]
                where = "" if obstacles is None else " with their layouts"
                raise ValueError(
                    f"{source}: {name} rows {rows} are in collision{where} (row {rows[0]}: {pairs})"
                )


@dataclass(frozen=True)
class PlanInputs:
    """A planner's checked queries: what :func:`check_plan_inputs` returns."""

    start64: np.ndarray  #: (B, dof) float64: the caller's own numbers, where a path starts
    goal64: np.ndarray  #: (B, dof) float64: the caller's own numbers, where a path ends
    obstacles: torch.Tensor | None = None  #: (B, K, 9) float64 layouts; None without randomised obstacles
    outside: np.ndarray | None = None  #: bool (B,): layouts outside the distribution; None as above
    device: torch.device = torch.device("cpu")  #: the scene's device and dtype, for ``start`` and ``goal``
    dtype: torch.dtype = torch.float32

    @property
    def start(self) -> torch.Tensor:
        """(B, dof) in the scene's dtype and device (made on demand: a compiled planner needs none)."""
        return torch.from_numpy(self.start64).to(device=self.device, dtype=self.dtype)

    @property
    def goal(self) -> torch.Tensor:
        """(B, dof) in the scene's dtype and device, as ``start``."""
        return torch.from_numpy(self.goal64).to(device=self.device, dtype=self.dtype)


def check_plan_inputs(
    scene: Scene,
    start: Any,
    goal: Any,
    obstacles: Any = None,
    allow_outside: bool = False,
    *,
    layouts: bool = True,
) -> PlanInputs:
    """The one input check of every planner's ``plan``: start and goal (B, dof) or (dof,),
    and on a scene with randomised obstacles each query's layout (``obstacles`` (K, 9) for all
    or (B, K, 9); None: the nominal layout), checked by the scene's layout space and
    ``allow_outside`` (:meth:`~mammrl.scene.layouts.LayoutSpace.check`); then every start and
    goal as :func:`check_queries` checks it, in its own layout, in the scene's precision.

    ``layouts=False``: a planner of one fixed workcell (PRM, OMPL): the queries are checked in
    the scene as it is and take no layout. Raises ``ValueError`` (or ``TypeError`` for
    non-numeric input) naming what is wrong, before anything is planned. Numpy throughout
    (tensors only where the scene's checks need them): each query pays this check.
    """
    # the path's end points are exactly the caller's start and goal, in float64
    s64 = as_array(start, scene.dof, name="plan: start")[0]
    g64 = as_array(goal, scene.dof, name="plan: goal")[0]
    lay = outside = None
    space = scene.layouts if layouts else None
    if space is None:
        if obstacles is not None:
            raise ValueError(f"plan: scene {scene.name!r} has no randomised obstacles: it takes no layout")
    else:
        given = space.nominal if obstacles is None else obstacles
        lay, outside = space.check(given, allow_outside, "plan: obstacles", s64.shape[0])
        lay = lay.to(device=scene.device)  # float64: validation in the caller's numbers
    _check_rows(scene, s64, g64, "plan", lay)
    return PlanInputs(s64, g64, lay, outside, scene.device, scene.dtype)


@dataclass
class QuerySet:
    """A batch of (start, goal) pairs, (B, dof) each, and on a scene with randomised obstacles
    optionally each query's layout, ``obstacles`` (B, K, 9) float64; among moving obstacles
    also their phases, ``phase`` (B, K) (the layout is then the obstacles at t = 0)."""

    start: torch.Tensor
    goal: torch.Tensor
    seed: int | None = None
    scene: str | None = None
    obstacles: torch.Tensor | None = None
    phase: torch.Tensor | None = None

    def __len__(self) -> int:
        return self.start.shape[0]

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        extra = {k: v for k, v in (("seed", self.seed), ("scene", self.scene)) if v is not None}
        if self.obstacles is not None:
            extra["obstacles"] = self.obstacles.cpu().double().numpy()
        if self.phase is not None:
            extra["phase"] = self.phase.cpu().double().numpy()
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, start=self.start.cpu().double().numpy(), goal=self.goal.cpu().double().numpy(), **extra)
        tmp.replace(path)  # atomic: a crash never leaves a half-written query file
        return path

    @classmethod
    def load(
        cls, path: str | Path, scene: Scene, min_distance: float = 0.0, allow_outside: bool = False
    ) -> QuerySet:
        """Read and validate a query file against ``scene``: on a scene with randomised
        obstacles its ``obstacles`` must lie inside the scene's distribution unless
        ``allow_outside``."""
        path = Path(path)
        if path.is_dir():
            raise ValueError(f"query file {str(path)!r} is a directory; expected an .npz file")
        if not path.is_file():
            raise FileNotFoundError(f"query file {str(path)!r} does not exist")
        expected = f"arrays 'start' and 'goal' of shape (B, {scene.dof})"
        if not zipfile.is_zipfile(path):  # np.load would take any other file for a pickle or .npy
            raise ValueError(
                f"query file {path} is not an .npz archive; expected {expected}, "
                "as written by numpy.savez or QuerySet.save"
            )
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except (OSError, ValueError, zipfile.BadZipFile) as e:
            raise ValueError(
                f"query file {path}: not a readable .npz archive ({e}); expected {expected}"
            ) from None
        missing = [k for k in ("start", "goal") if k not in arrays]
        if missing:
            raise ValueError(
                f"query file {path}: missing array(s) {missing}; expected {expected}, found {sorted(arrays)}"
            )
        start, goal = arrays["start"], arrays["goal"]
        seed = int(arrays["seed"]) if "seed" in arrays else None
        name = str(arrays["scene"]) if "scene" in arrays else None
        for key, arr in (("start", start), ("goal", goal)):
            shape = np.shape(arr)  # a member that is not a .npy array reads as bytes: shape ()
            if len(shape) != 2 or shape[1] != scene.dof:
                raise ValueError(f"query file {path}: {key!r} must have shape (B, {scene.dof}), got {shape}")
        obstacles = None
        if "obstacles" in arrays and scene.layouts is None:
            raise ValueError(
                f"query file {path} carries layouts ('obstacles'), but scene {scene.name!r} has no "
                "randomised obstacles"
            )
        if scene.layouts is not None:
            if "obstacles" not in arrays:
                raise ValueError(
                    f"query file {path}: scene {scene.name!r} draws a layout per query, and the file has "
                    f"no 'obstacles' array; expected one layout per query, shape "
                    f"({len(start)}, {scene.layouts.shape[0]}, 9)"
                )
            obstacles, _ = scene.layouts.check(
                arrays["obstacles"], allow_outside, name=f"query file {path}: 'obstacles'"
            )
            if len(obstacles) != len(start):
                raise ValueError(
                    f"query file {path}: 'obstacles' must have one layout per query, shape "
                    f"({len(start)}, {scene.layouts.shape[0]}, 9), got {np.shape(arrays['obstacles'])}"
                )
        phase = _file_phases(path, arrays, scene, len(start))
        if phase is not None:
            obstacles = scene.layouts.at(0.0, phase, obstacles)
        check_queries(scene, start, goal, min_distance, source=f"query file {path}", obstacles=obstacles)
        # the file's own float64 numbers: a plan starts and ends exactly where the file says
        s = torch.as_tensor(start, dtype=torch.float64, device=scene.device)
        g = torch.as_tensor(goal, dtype=torch.float64, device=scene.device)
        return cls(s, g, seed, name, obstacles, phase)


def make_query_set(
    scene: Scene,
    n: int,
    seed: int,
    min_distance: float,
    per_layout: int | None = None,
    validation: bool = False,
) -> QuerySet:
    """A seeded evaluation set, drawn like the environment's resets but from the evaluation
    stream of ``seed``, so it is disjoint from anything training draws. On a scene with
    randomised obstacles the set also draws layouts: ``n / per_layout`` of them (``per_layout``
    queries each; None: one per query), so its layouts are never those of training.

    ``validation=True`` draws from the validation streams instead: the held-out set that
    training evaluates on and picks its best checkpoint by, kept apart from the evaluation's
    so that the checkpoint an evaluation plans with was never chosen on its queries."""
    query_stream, layout_stream = (
        (Stream.VALID, Stream.VALID_LAYOUT) if validation else (Stream.EVAL, Stream.LAYOUT)
    )
    generator = stream_generator(seed, query_stream, scene.device)
    obstacles = None
    if scene.layouts is not None:
        per = per_layout or 1
        if n % per:
            raise ValueError(
                f"a layout query set of {n} queries cannot have {per} queries per layout "
                "(eval.num_queries / eval.queries_per_layout, or queries.num / queries.per_layout)"
            )
        layout_gen = stream_generator(seed, layout_stream)
        layouts = scene.sample_layouts(n // per, generator=layout_gen)
        obstacles = torch.from_numpy(np.repeat(layouts, per, axis=0)).to(scene.device)
    phase = None
    if scene.has_motion:  # every query its own phases
        phase = scene.layouts.sample_phases(n, layout_gen)
        obstacles = scene.layouts.at(0.0, phase, obstacles).to(scene.device)
    start, goal = sample_queries(
        scene, n, generator, min_distance, None if obstacles is None else obstacles.to(scene.dtype)
    )
    return QuerySet(start, goal, seed, scene.name, obstacles, phase)


def _file_phases(path: Path, arrays: dict, scene: Scene, n: int) -> torch.Tensor | None:
    """A query file's ``phase`` (B, K), checked: needed among moving obstacles, else refused."""
    moving = scene.has_motion
    if "phase" not in arrays:
        if moving:
            raise ValueError(
                f"query file {path}: scene {scene.name!r} has moving obstacles, and the file has no "
                f"'phase' array; expected their phases per query, shape ({n}, {scene.layouts.shape[0]})"
            )
        return None
    if not moving:
        raise ValueError(
            f"query file {path} carries phases ('phase'), but scene {scene.name!r} has none moving"
        )
    phase = np.asarray(arrays["phase"])
    want = (n, scene.layouts.shape[0])
    if phase.shape != want or not np.issubdtype(phase.dtype, np.floating) or not np.isfinite(phase).all():
        raise ValueError(
            f"query file {path}: 'phase' must be finite floats of shape {want}, "
            f"got {phase.dtype} {phase.shape}"
        )
    return torch.as_tensor(phase, dtype=torch.float64)
