"""The contract every planner keeps (:class:`Planner`), the result type it returns, and the
path checks every planner shares."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch

from mammrl.scene import Scene

__all__ = ["PlanResult", "Planner", "TimedPlanResult", "path_cost", "path_costs", "validate_paths"]


@dataclass
class PlanResult:
    """Batched planning outcome. ``paths[i]`` runs from exactly start[i] to exactly goal[i]
    (an (L_i, dof) float64 array) or is None on failure; ``cost`` is inf on failure."""

    success: np.ndarray  # bool (B,)
    paths: list[np.ndarray | None]
    cost: np.ndarray  # (B,) joint-space length in radians
    time_s: float  # wall time of the call
    reason: list[str] = field(default_factory=list)  # per query: "" on success, else why it failed
    #: bool (B,): queries planned in a layout outside the scene's distribution (allow_outside)
    outside: np.ndarray | None = None
    #: (B,) seconds per query where the planner accounts them itself (a build shared by a
    #: layout's queries, mammrl.planners.layouts); None: the call's time is the measure
    query_time_s: np.ndarray | None = None
    #: per query, who answered it where the planner records it (the learned planner with a
    #: fallback): "learned", the fallback's name, or "" for a failure; None: not recorded
    planner: list[str] | None = None

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.success)) if len(self.success) else float("nan")


@dataclass
class TimedPlanResult(PlanResult):
    """A :class:`PlanResult` whose paths are timed: ``times[i]`` (L_i,) seconds of each waypoint
    (None on failure), and ``collided`` (B,) where every rollout of a query ended with the arm hit."""

    times: list[np.ndarray | None] | None = None
    collided: np.ndarray | None = None

    @property
    def duration(self) -> np.ndarray:
        """(B,) seconds from start to goal, inf on failure: the plan's execution time."""
        return np.array([np.inf if t is None else float(t[-1]) for t in (self.times or [])])


@runtime_checkable
class Planner(Protocol):
    """What evaluation, benchmarks and the CLI call on any planner: one batched call.

    ``start`` and ``goal`` are (B, dof) or (dof,); on a scene with randomised obstacles
    ``obstacles`` is each query's layout ((K, 9) for all or (B, K, 9)), and
    ``allow_outside`` plans layouts outside the scene's ranges (flagged in the result)
    instead of refusing them. Bad input is a ``ValueError`` before anything is planned."""

    scene: Scene

    def plan(self, start: Any, goal: Any, obstacles: Any = None, allow_outside: bool = False) -> PlanResult:
        """Plan every query; ``PlanResult.paths[i]`` joins exactly start[i] and goal[i] or is None."""
        ...


def path_cost(path: np.ndarray) -> float:
    """Sum of the Euclidean lengths of the path's segments over the whole joint vector."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def path_costs(paths: list[np.ndarray | None]) -> np.ndarray:
    """(B,) float64: :func:`path_cost` of each path, inf where there is none (a failure)."""
    return np.array([np.inf if p is None else path_cost(p) for p in paths], dtype=np.float64)


def validate_paths(
    scene: Scene, paths: list[np.ndarray | None], max_step: float, obstacles: torch.Tensor | None = None
) -> np.ndarray:
    """bool (B,): every segment of each path is valid at joint-space spacing <= max_step
    (one batched ``segment_valid`` call over all segments of all paths), path i in layout
    ``obstacles[i]`` ((B, K, 9), a scene with randomised obstacles) if given. None is False."""
    ok = np.zeros(len(paths), dtype=bool)
    idx = [i for i, p in enumerate(paths) if p is not None]
    if not idx:
        return ok
    segs0 = np.concatenate([paths[i][:-1] for i in idx])
    segs1 = np.concatenate([paths[i][1:] for i in idx])
    owner = np.concatenate([[i] * (len(paths[i]) - 1) for i in idx]).astype(int)
    lay = None if obstacles is None else torch.as_tensor(obstacles)
    if lay is not None and lay.dim() == 2:  # one layout (K, 9) for every path
        lay = lay.expand(len(paths), -1, -1)
    if len(segs0):
        own = None if lay is None else lay[torch.as_tensor(owner)]
        valid = scene.segment_valid(torch.as_tensor(segs0), torch.as_tensor(segs1), max_step, obstacles=own)
        valid = valid.cpu().numpy()
    else:
        valid = np.zeros(0, dtype=bool)
    own = None if lay is None else lay[torch.as_tensor(idx + idx)]
    ends = scene.is_valid(
        torch.as_tensor(np.stack([paths[i][0] for i in idx] + [paths[i][-1] for i in idx])), obstacles=own
    )
    ends = ends.cpu().numpy().reshape(2, -1).all(0)
    for j, i in enumerate(idx):
        ok[i] = bool(ends[j]) and bool(valid[owner == i].all())
    return ok
