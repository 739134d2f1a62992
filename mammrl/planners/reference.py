"""A near-optimal reference for the optimality gap: the straight segment where it is valid,
otherwise the shortest path on a dense k-nearest PRM* roadmap (k = ceil(e (1 + 1/d) log n),
the asymptotically optimal connection rule of Karaman & Frazzoli 2011), then shortcut:
from each waypoint jump to the farthest later one that the straight segment reaches."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import torch

from mammrl.planners.prm import PRMParams, PRMPlanner
from mammrl.planners.result import PlanResult, path_costs
from mammrl.scene import Scene

__all__ = ["ReferencePlanner", "shortcut"]


def shortcut(scene: Scene, path: np.ndarray, step: float) -> np.ndarray:
    """Greedy shortcutting: from each kept waypoint, the farthest later waypoint whose straight
    segment is valid (all candidates of a waypoint checked in one batch)."""
    out, i = [path[0]], 0
    while i < len(path) - 1:
        later = np.arange(i + 1, len(path))
        a = torch.as_tensor(np.repeat(path[i][None], len(later), 0))
        ok = scene.segment_valid(a, torch.as_tensor(path[later]), step).cpu().numpy()
        j = int(later[np.nonzero(ok)[0].max()]) if ok.any() else i + 1
        out.append(path[j])
        i = j
    return np.stack(out)


class ReferencePlanner:
    """``ReferencePlanner(scene, n_samples=..., seed=...).plan(start, goal)``: a dense PRM* whose
    k follows from ``n_samples`` and the dimension, then shortcutting. ``kw`` goes to
    :class:`PRMPlanner` (``cache_dir``)."""

    def __init__(
        self, scene: Scene, n_samples: int = 35_000, seed: int = 0, edge_step: float = 0.01, **kw: Any
    ):
        PRMParams(n_samples=n_samples, seed=seed, edge_step=edge_step)  # checked before k uses them
        k = math.ceil(math.e * (1 + 1 / scene.dof) * math.log(n_samples))
        self.prm = PRMPlanner(scene, n_samples=n_samples, k=k, seed=seed, edge_step=edge_step, **kw)
        self.scene, self.edge_step = scene, edge_step

    def plan(self, start: Any, goal: Any) -> PlanResult:
        base = self.prm.plan(start, goal)
        t0 = time.perf_counter()
        paths = [None if p is None else shortcut(self.scene, p, self.edge_step) for p in base.paths]
        elapsed = base.time_s + time.perf_counter() - t0
        return PlanResult(base.success, paths, path_costs(paths), elapsed, base.reason)
