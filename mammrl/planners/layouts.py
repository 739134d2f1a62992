"""Planners that build on one workcell, run over queries that each carry their own layout.

PRM and the reference build a roadmap for one fixed set of obstacles. On a scene with
randomised obstacles (:mod:`mammrl.scene.layouts`) :class:`PerLayoutPlanner` groups the
queries by layout and, per layout, builds the planner on ``scene.with_obstacles(layout)``
and plans that layout's queries: what such a planner must do when the cell changes. Each
query's time is its share of its layout's build (the roadmap's own build time, also when it
comes from the cache) plus its share of the planning call.

Layouts can be planned in parallel processes (``workers``, spawned, one thread each: each
layout's build and queries in one of them); the factory must then be picklable (a
module-level function or a ``functools.partial`` of one, as
:func:`mammrl.planners.factory.make_prm`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any

import numpy as np
import torch

from mammrl.planners.result import PlanResult, path_costs
from mammrl.scene import Scene, SceneSpec
from mammrl.validation import as_batch

__all__ = ["LayoutScenes", "PerLayoutPlanner", "layout_groups", "needs_layouts", "plan_in_layouts"]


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


def _roadmap_of(planner: Any):
    """The roadmap a planner builds on its scene (PRM's own, the reference's PRM's), or None."""
    if hasattr(planner, "roadmap"):
        return planner.roadmap
    if hasattr(planner, "prm"):
        return planner.prm.roadmap
    return None


def _plan_layout(
    make: Callable[[Scene], Any],
    scene: Scene,
    start: torch.Tensor,
    goal: torch.Tensor,
    joints: torch.Tensor | None = None,
) -> tuple[list, list[str], float, float]:
    """One layout's job: build the planner on its fixed scene, plan its queries; (paths,
    reasons, the roadmap's build seconds, the planning call's seconds). ``joints`` (bool
    (dof,)): a family's cell, whose scene has those of the queries' joints only; its paths
    come back with the other joints where the queries hold them."""
    planner = make(scene)
    roadmap = _roadmap_of(planner)
    build = 0.0 if roadmap is None else float(roadmap.build_s)
    if joints is None:
        res = planner.plan(start, goal)
        paths = list(res.paths)
    else:
        res = planner.plan(start[:, joints], goal[:, joints])
        paths = [None if p is None else _embed(p, s, joints) for p, s in zip(res.paths, start, strict=True)]
    return paths, list(res.reason) or [""] * len(start), build, res.time_s


def _embed(path: np.ndarray, start: torch.Tensor, joints: torch.Tensor) -> np.ndarray:
    """A cell's path (L, n) in the template's joints (L, dof): the others held at the start's."""
    full = np.repeat(start.double().cpu().numpy()[None], len(path), axis=0)
    full[:, joints.cpu().numpy()] = path
    return full


def _plan_layout_in_worker(
    make: Callable[[Scene], Any],
    spec: SceneSpec,
    start: torch.Tensor,
    goal: torch.Tensor,
    joints: torch.Tensor | None = None,
):
    """:func:`_plan_layout` in a worker process, with one thread, from the layout's fixed spec."""
    torch.set_num_threads(1)
    return _plan_layout(make, Scene(spec), start, goal, joints)


class PerLayoutPlanner:
    """``PerLayoutPlanner(scene, make).plan(start, goal, obstacles)``: ``make(fixed_scene)``
    builds a planner (with a ``roadmap`` to build, or not) per distinct layout of the queries,
    which then plans that layout's queries in one call."""

    def __init__(
        self,
        scene: Scene,
        make: Callable[[Scene], Any],
        scenes: LayoutScenes | None = None,
        workers: int = 1,
    ):
        if not (isinstance(workers, int) and workers >= 1):
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers = workers
        if scene.layouts is None:
            raise ValueError(
                f"scene {scene.name!r} has no randomised obstacles: plan it with the planner itself"
            )
        self.scene, self.make = scene, make
        self.scenes = scenes or LayoutScenes(scene)
        #: per layout planned so far: (its rows' count, build seconds, planning seconds)
        self.builds: list[tuple[int, float, float]] = []

    def _each_layout(self, groups, s: torch.Tensor, g: torch.Tensor):
        """Per layout group, :func:`_plan_layout`'s answer: here, or in ``workers`` spawned
        processes of one thread each."""
        jobs = [(layout, torch.as_tensor(rows), self._joints(layout)) for layout, rows in groups]
        if self.workers <= 1:
            return [
                _plan_layout(self.make, self.scenes[layout], s[idx], g[idx], joints)
                for layout, idx, joints in jobs
            ]
        env = os.environ.get("OMP_NUM_THREADS")
        os.environ["OMP_NUM_THREADS"] = "1"  # the spawned workers' threads
        try:
            with ProcessPoolExecutor(self.workers, mp_context=get_context("spawn")) as pool:
                futures = [
                    pool.submit(
                        _plan_layout_in_worker,
                        self.make,
                        self.scene.layouts.fixed_spec(self.scene.spec, layout),
                        s[idx],
                        g[idx],
                        joints,
                    )
                    for layout, idx, joints in jobs
                ]
                return [f.result() for f in futures]
        finally:
            if env is None:
                os.environ.pop("OMP_NUM_THREADS")
            else:
                os.environ["OMP_NUM_THREADS"] = env

    def _joints(self, layout: np.ndarray) -> torch.Tensor | None:
        """bool (dof,): the joints of a family's cell (None: a layout's scene has them all)."""
        mask = self.scene.joint_mask(torch.as_tensor(layout)[None])
        return None if mask is None else mask[0].cpu()

    def plan(self, start: Any, goal: Any, obstacles: Any = None, allow_outside: bool = False) -> PlanResult:
        t0 = time.perf_counter()
        if obstacles is None:
            raise ValueError("PerLayoutPlanner.plan needs obstacles: one layout per query, (B, K, 9)")
        s = as_batch(start, self.scene.dof, name="start", dtype=torch.float64)[0]
        g = as_batch(goal, self.scene.dof, name="goal", dtype=torch.float64)[0]
        if len(g) != len(s):
            raise ValueError(f"plan: {len(s)} starts and {len(g)} goals; expected as many goals")
        lay, outside = self.scene.layouts.check(obstacles, allow_outside, "plan: obstacles", len(s))
        b = len(s)
        paths: list[np.ndarray | None] = [None] * b
        reason = [""] * b
        per_query = np.zeros(b)
        groups = layout_groups(lay)
        for (_, rows), (got, why, build, plan_s) in zip(groups, self._each_layout(groups, s, g), strict=True):
            for j, i in enumerate(rows):
                paths[i], reason[i] = got[j], why[j]
            per_query[rows] = (build + plan_s) / len(rows)
            self.builds.append((len(rows), build, plan_s))
        success = np.array([p is not None for p in paths])
        elapsed = time.perf_counter() - t0
        return PlanResult(success, paths, path_costs(paths), elapsed, reason, outside, per_query)


def needs_layouts(scene: Scene, obstacles: Any, allow_outside: bool) -> bool:
    """Whether a planner of one fixed workcell plans these queries through
    :func:`plan_in_layouts`: layouts are given (on a scene without randomised obstacles that
    is the error it raises), or layouts outside the layout space are allowed on a scene that
    has them; ``allow_outside`` alone on a fixed scene changes nothing."""
    return obstacles is not None or (allow_outside and scene.layouts is not None)


def plan_in_layouts(
    scene: Scene,
    make: Callable[[Scene], Any],
    start: Any,
    goal: Any,
    obstacles: Any,
    allow_outside: bool = False,
) -> PlanResult:
    """The ``obstacles=`` branch of a planner of one fixed workcell (PRM, the reference; OMPL
    for layouts outside the distribution): on a scene with randomised obstacles each query is
    planned by ``make(fixed_scene)`` in its own layout (:class:`PerLayoutPlanner`); on any other
    scene a layout is refused with the planners' one message
    (:func:`~mammrl.problem.queries.check_plan_inputs`)."""
    if scene.layouts is None:
        from mammrl.problem.queries import check_plan_inputs

        check_plan_inputs(scene, start, goal, obstacles, allow_outside)  # raises: no layouts here
    return PerLayoutPlanner(scene, make).plan(start, goal, obstacles, allow_outside)
