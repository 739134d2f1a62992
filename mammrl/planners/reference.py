"""A near-optimal reference for the optimality gap: the straight segment where it is valid,
otherwise the shortest path on a dense k-nearest PRM* roadmap (k = ceil(e (1 + 1/d) log n),
the asymptotically optimal connection rule of Karaman & Frazzoli 2011), then shortcut:
from each waypoint jump to the farthest later one that the straight segment reaches, then
shortened further by partial shortcuts between points inside segments (Geraerts & Overmars
2007): a roadmap's vertices rarely lie on the shortest path, and in 9 to 18 dimensions the
greedy shortcut alone leaves paths that a learned planner's shortcut paths beat."""

from __future__ import annotations

import hashlib
import math
import time
from typing import Any

import numpy as np
import torch

from mammrl.planners.layouts import needs_layouts, plan_in_layouts
from mammrl.planners.prm import PRMParams, PRMPlanner
from mammrl.planners.result import PlanResult, path_costs
from mammrl.scene import Scene

__all__ = ["ReferencePlanner", "partial_shortcuts", "shortcut"]


def shortcut(scene: Scene, path: np.ndarray, step: float, obstacles: Any = None) -> np.ndarray:
    """Greedy shortcutting: from each kept waypoint, the farthest later waypoint whose straight
    segment is valid (all candidates of a waypoint checked in one batch); ``obstacles``: the
    path's layout (K, 9), on a scene with randomised obstacles."""
    out, i = [path[0]], 0
    while i < len(path) - 1:
        later = np.arange(i + 1, len(path))
        a = torch.as_tensor(np.repeat(path[i][None], len(later), 0))
        ok = scene.segment_valid(a, torch.as_tensor(path[later]), step, obstacles=obstacles).cpu().numpy()
        j = int(later[np.nonzero(ok)[0].max()]) if ok.any() else i + 1
        out.append(path[j])
        i = j
    return np.stack(out)


def partial_shortcuts(
    scene: Scene, path: np.ndarray, step: float, rounds: int = 24, proposals: int = 32, seed: int = 0
) -> np.ndarray:
    """Shorten ``path`` by straight segments between points anywhere along it: each round
    draws ``proposals`` pairs of arc-length positions, checks their segments in one batch and
    splices in the valid one that saves the most length. The ends never move; a path is only
    replaced by a shorter valid one."""
    rng = np.random.default_rng(seed)
    for _ in range(rounds):
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        if len(path) < 3 or arc[-1] <= 0:
            break
        s = np.sort(rng.uniform(0.0, arc[-1], (proposals, 2)), axis=1)
        idx = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(seg) - 1)  # segment of each point
        frac = (s - arc[idx]) / np.where(seg[idx] > 0, seg[idx], 1.0)
        pts = path[idx] + frac[..., None] * (path[idx + 1] - path[idx])  # (P, 2, dof)
        saved = (s[:, 1] - s[:, 0]) - np.linalg.norm(pts[:, 1] - pts[:, 0], axis=1)
        keep = (idx[:, 1] > idx[:, 0]) & (saved > 1e-9)  # on different segments: a corner is cut
        if not keep.any():
            continue
        cand = np.nonzero(keep)[0]
        # the spliced path's three new segments, each checked as validation will check it
        # (a piece of a valid segment is sampled at other points than the whole was)
        a0, a1 = path[idx[cand, 0]], pts[cand, 0]
        b0, b1 = pts[cand, 1], path[idx[cand, 1] + 1]
        q0 = torch.from_numpy(np.concatenate([a0, a1, b0]))
        q1 = torch.from_numpy(np.concatenate([a1, b0, b1]))
        ok = scene.segment_valid(q0, q1, step).cpu().numpy().reshape(3, -1).all(0)
        if not ok.any():
            continue
        best = cand[ok][np.argmax(saved[cand[ok]])]
        (i, j), (a, b) = idx[best], pts[best]
        path = np.concatenate([path[: i + 1], a[None], b[None], path[j + 1 :]])
    return path


def _seed(path: np.ndarray) -> int:
    """A query's own seed (from its start and goal), so a batch plans as each query alone."""
    return int.from_bytes(hashlib.sha256(path[0].tobytes() + path[-1].tobytes()).digest()[:8], "little")


class ReferencePlanner:
    """``ReferencePlanner(scene, n_samples=..., seed=...).plan(start, goal)``: a dense PRM* whose
    k follows from ``n_samples`` and the dimension, then shortcutting. ``kw`` goes to
    :class:`PRMPlanner` (``cache_dir``)."""

    def __init__(
        self,
        scene: Scene,
        n_samples: int = 35_000,
        seed: int = 0,
        edge_step: float = 0.01,
        lazy: bool = False,
        **kw: Any,
    ):
        PRMParams(
            n_samples=n_samples, seed=seed, edge_step=edge_step, lazy=lazy
        )  # checked before k uses them
        k = math.ceil(math.e * (1 + 1 / scene.dof) * math.log(n_samples))
        self.prm = PRMPlanner(
            scene, n_samples=n_samples, k=k, seed=seed, edge_step=edge_step, lazy=lazy, **kw
        )
        self.scene, self.edge_step = scene, edge_step
        self._args = {"n_samples": n_samples, "seed": seed, "edge_step": edge_step, "lazy": lazy, **kw}

    def plan(self, start: Any, goal: Any, obstacles: Any = None, allow_outside: bool = False) -> PlanResult:
        """Plan B queries: the dense roadmap's paths, shortcut. ``obstacles``: each query's
        layout, planned in its fixed scene (:func:`~mammrl.planners.layouts.plan_in_layouts`)."""
        if needs_layouts(self.scene, obstacles, allow_outside):
            return plan_in_layouts(self.scene, self._on, start, goal, obstacles, allow_outside)
        base = self.prm.plan(start, goal)
        t0, step = time.perf_counter(), self.edge_step
        paths = [
            None
            if p is None
            else partial_shortcuts(self.scene, shortcut(self.scene, p, step), step, seed=_seed(p))
            for p in base.paths
        ]
        elapsed = base.time_s + time.perf_counter() - t0
        return PlanResult(base.success, paths, path_costs(paths), elapsed, base.reason)

    def _on(self, scene: Scene) -> ReferencePlanner:
        """This planner's parameters on another (fixed) scene."""
        return ReferencePlanner(scene, **self._args)
