"""Planners that build on one workcell, run over queries that each carry their own layout.

PRM and the reference build a roadmap for one fixed set of obstacles. On a scene with
randomised obstacles (:mod:`mammrl.scene.layouts`) :class:`PerLayoutPlanner` groups the
queries by layout and, per layout, builds the planner on ``scene.with_obstacles(layout)``
and plans that layout's queries: what such a planner must do when the cell changes. Each
query's time is its share of its layout's build (the roadmap's own build time, also when it
comes from the cache) plus its share of the planning call.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from mammrl.planners.result import PlanResult, path_costs
from mammrl.scene import Scene

__all__ = ["LayoutScenes", "PerLayoutPlanner", "layout_groups"]


def layout_groups(obstacles: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """The distinct layouts of (B, K, 9) ``obstacles``, in order of first appearance, each with
    the indices of its rows: [(layout (K, 9), rows), ...]."""
    lay = np.asarray(torch.as_tensor(obstacles).double().cpu().numpy())
    flat = lay.reshape(len(lay), -1)
    _, first, inverse = np.unique(flat, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(first)
    return [(lay[first[g]], np.nonzero(inverse == g)[0]) for g in order]


class LayoutScenes:
    """``scenes[layout]``: the fixed scene of a layout ((K, 9)), built once per layout."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self._cache: dict[bytes, Scene] = {}

    def __getitem__(self, layout: Any) -> Scene:
        arr = np.ascontiguousarray(torch.as_tensor(layout).double().cpu().numpy())
        key = arr.tobytes()
        if key not in self._cache:
            self._cache[key] = self.scene.with_obstacles(arr)
        return self._cache[key]


class PerLayoutPlanner:
    """``PerLayoutPlanner(scene, make).plan(start, goal, obstacles)``: ``make(fixed_scene)``
    builds a planner (with a ``roadmap`` to build, or not) per distinct layout of the queries,
    which then plans that layout's queries in one call."""

    def __init__(self, scene: Scene, make: Callable[[Scene], Any], scenes: LayoutScenes | None = None):
        if scene.layouts is None:
            raise ValueError(
                f"scene {scene.name!r} has no randomised obstacles: plan it with the planner itself"
            )
        self.scene, self.make = scene, make
        self.scenes = scenes or LayoutScenes(scene)
        #: per layout planned so far: (its rows' count, build seconds, planning seconds)
        self.builds: list[tuple[int, float, float]] = []

    def plan(self, start: Any, goal: Any, obstacles: Any = None, allow_outside: bool = False) -> PlanResult:
        t0 = time.perf_counter()
        if obstacles is None:
            raise ValueError("PerLayoutPlanner.plan needs obstacles: one layout per query, (B, K, 9)")
        lay, outside = self.scene.layouts.check(obstacles, allow_outside, "plan: obstacles")
        s = torch.as_tensor(np.asarray(start, dtype=np.float64)) if not torch.is_tensor(start) else start
        g = torch.as_tensor(np.asarray(goal, dtype=np.float64)) if not torch.is_tensor(goal) else goal
        if len(lay) == 1:
            lay = lay.expand(len(s), -1, -1)
        b = len(s)
        paths: list[np.ndarray | None] = [None] * b
        reason = [""] * b
        per_query = np.zeros(b)
        for layout, rows in layout_groups(lay):
            planner = self.make(self.scenes[layout])
            roadmap = getattr(planner, "roadmap", None)
            if roadmap is None and hasattr(planner, "prm"):  # the reference: a PRM inside
                roadmap = planner.prm.roadmap
            build = 0.0 if roadmap is None else float(roadmap.build_s)
            idx = torch.as_tensor(rows)
            res = planner.plan(s[idx], g[idx])
            for j, i in enumerate(rows):
                paths[i] = res.paths[j]
                reason[i] = res.reason[j] if res.reason else ""
            per_query[rows] = (build + res.time_s) / len(rows)
            self.builds.append((len(rows), build, res.time_s))
        success = np.array([p is not None for p in paths])
        elapsed = time.perf_counter() - t0
        return PlanResult(success, paths, path_costs(paths), elapsed, reason, outside, per_query)
