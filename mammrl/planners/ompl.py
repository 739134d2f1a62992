"""OMPL's planners (the ``ompl`` package, Python bindings of OMPL 2) as baselines.

Each query is one OMPL problem in the scene's joint space (a ``RealVectorStateSpace`` with
the joint limits): the state validity checker is the scene's compiled single-configuration
check, the motion validator its certified segment check at ``validate_step`` (the spacing
every path is validated at), so OMPL plans under the same rules as every other planner.
The planner runs until it has a solution (RRT-Connect) or until ``time_limit`` seconds
(the asymptotically optimal ones, which keep improving); OMPL's path simplification then
shortens the path, which is kept only if it passes the certified check at ``validate_step``:
OMPL's simplifier can return a path that fails it (with the warning "Solution path may
slightly touch on an invalid region"), and then the unsimplified path, every motion of which
the search checked, is returned. A query without an exact solution in the time limit is a
failure with its reason, never an error; a start or goal outside the limits or in collision
is an error, as for every planner. OMPL's seed generator is set to ``seed`` before every query, so that
a query's random draws do not depend on the queries, planners or tests before it in the
process: RRT-Connect gives a query the same path on every call; the planners that run to
their time limit (and PRM*'s solution-checking thread) still depend on the clock.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch

from mammrl.planners.layouts import plan_in_layouts
from mammrl.planners.result import PlanResult, path_costs, validate_paths
from mammrl.problem.queries import check_plan_inputs
from mammrl.scene import Scene

__all__ = ["OMPL_PLANNERS", "OMPLParams", "OMPLPlanner"]

#: name in configs -> (OMPL class, time limit per query in seconds by default)
OMPL_PLANNERS: dict[str, tuple[str, float]] = {
    "rrt_connect": ("RRTConnect", 1.0),
    "prm_star": ("PRMstar", 0.1),
    "bit_star": ("BITstar", 0.1),
    "aorrtc": ("AORRTC", 0.1),  # OMPL 2's asymptotically optimal RRT-Connect
}


def _import_ompl():
    try:
        from ompl import base, geometric, util
    except ImportError as e:  # pragma: no cover - ompl installs on the supported platforms
        raise ImportError(
            "the OMPL baselines need the 'ompl' package (Python bindings of OMPL 2): pip install ompl"
        ) from e
    return base, geometric, util


def positive(x: Any) -> bool:
    """A finite number > 0 (not a bool): what every time and spacing parameter must be."""
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def joint_space(base: Any, scene: Scene) -> Any:
    """OMPL's ``RealVectorStateSpace`` of the scene's joints, bounded by their limits."""
    space = base.RealVectorStateSpace(scene.dof)
    bounds = base.RealVectorBounds(scene.dof)
    for j in range(scene.dof):
        bounds.setLow(j, float(scene.joint_low[j]))
        bounds.setHigh(j, float(scene.joint_high[j]))
    space.setBounds(bounds)
    return space


@dataclass(frozen=True)
class OMPLParams:
    planner: str = "rrt_connect"
    time_limit: float | None = None  # seconds per query; None: the planner's default above
    simplify: bool = True
    validate_step: float = 0.01
    seed: int = 0

    def __post_init__(self):
        if self.planner not in OMPL_PLANNERS:
            raise ValueError(f"planner={self.planner!r} is unknown; expected one of {list(OMPL_PLANNERS)}")

        if self.time_limit is not None and not positive(self.time_limit):
            raise ValueError(
                f"time_limit={self.time_limit!r} is invalid; expected null or a positive number of seconds"
            )
        if not positive(self.validate_step):
            raise ValueError(f"validate_step={self.validate_step!r} is invalid; expected a positive number")

    @property
    def seconds(self) -> float:
        return OMPL_PLANNERS[self.planner][1] if self.time_limit is None else float(self.time_limit)


class OMPLPlanner:
    """``OMPLPlanner(scene, planner="rrt_connect").plan(start, goal)``: one OMPL problem per query."""

    def __init__(self, scene: Scene, **params: Any):
        self.params = OMPLParams(**params)
        self.scene = scene
        self._base, self._geometric, self._util = _import_ompl()
        self._util.setLogLevel(self._util.LogLevel.LOG_WARN)

    def _on(self, scene: Scene) -> OMPLPlanner:
        """This planner's parameters on another (fixed) scene."""
        return OMPLPlanner(scene, **asdict(self.params))

    def _seed(self) -> None:
        """Reset OMPL's seed generator, so that the generators a query makes after this (its
        planner's, its samplers', the simplifier's) get the same seeds on every query. OMPL
        logs an error when its seed is set after its first draw (generators made before keep
        their streams); a query uses none of those, so it is silenced."""
        util = self._util
        util.setLogLevel(util.LogLevel.LOG_NONE)
        try:
            util.RNG.setSeed(self.params.seed + 1)  # OMPL refuses 0
        finally:
            util.setLogLevel(util.LogLevel.LOG_WARN)

    def _setup(self, layout: np.ndarray | None = None):
        """A fresh OMPL problem whose checks are the scene's in ``layout`` ((1, K, 9); None: the
        scene's own obstacles)."""
        ob, og = self._base, self._geometric
        dof, scene, step = self.scene.dof, self.scene, self.params.validate_step
        space = joint_space(ob, scene)
        setup = og.SimpleSetup(space)
        checker = scene.compiled

        def state(s) -> np.ndarray:
            return np.array(s[0:dof], dtype=np.float64)

        setup.setStateValidityChecker(lambda s: bool(checker.is_valid(state(s), layout)))

        class Motion(ob.MotionValidator):
            def checkMotion(self, s1, s2):  # noqa: N802 - OMPL's name
                return bool(checker.segment_valid(state(s1), state(s2), step, obstacles=layout))

        si = setup.getSpaceInformation()
        motion = Motion(si)
        si.setMotionValidator(motion)
        planner = getattr(og, OMPL_PLANNERS[self.params.planner][0])(si)
        setup.setPlanner(planner)
        return setup, space, state, motion

    def plan(
        self,
        start: Any,
        goal: Any,
        obstacles: Any = None,
        allow_outside: bool = False,
        *,
        approaches: list[np.ndarray | None] | None = None,
    ) -> PlanResult:
        """Plan B queries (start and goal (B, dof) or (dof,)), one OMPL problem each;
        ``obstacles``: on a scene with randomised obstacles each query's layout ((K, 9) or
        (B, K, 9)), which the checks take as the learned planner's do; a layout outside the
        distribution (``allow_outside``) is planned in its own fixed scene
        (:func:`~mammrl.planners.layouts.plan_in_layouts`).

        ``approaches`` (the learned planner's fallback): per query None or a path (k, dof)
        from exactly its start whose moves are already certified at ``validate_step`` in the
        query's layout (they are not checked again): every point of it starts the search, and
        the path found is the approach up to the point the search's path starts at, then that
        path, simplified as a whole."""
        t0 = time.perf_counter()
        checked = check_plan_inputs(self.scene, start, goal, obstacles, allow_outside)
        per_cell = self.scene.cells is not None  # a family's cell: in its own scene, its own joints
        if per_cell or (checked.outside is not None and checked.outside.any()):
            return plan_in_layouts(self.scene, self._on, start, goal, obstacles, allow_outside)
        s64, g64 = checked.start64, checked.goal64
        approaches = _check_approaches(approaches, s64)
        lay = None if obstacles is None else checked.obstacles.cpu().numpy()  # None: the nominal
        paths: list[np.ndarray | None] = []
        reason: list[str] = []
        for i, (a, b) in enumerate(zip(s64, g64, strict=True)):
            self._seed()  # before anything of the query draws
            # a fresh problem: no state kept between queries
            setup, space, state, motion = self._setup(None if lay is None else lay[i : i + 1])
            setup.setStartAndGoalStates(_state_of(space, a), _state_of(space, b))
            near = approaches[i]
            for point in () if near is None else near[1:]:
                setup.addStartState(_state_of(space, point))
            setup.solve(self.params.seconds)
            if not setup.haveExactSolutionPath():
                paths.append(None)
                reason.append(f"{self.params.planner}: no exact solution in {self.params.seconds:g} s")
                continue
            if near is not None and len(near) > 1:
                _continue_approach(setup.getSolutionPath(), near, space, state)
            found = _states(setup.getSolutionPath(), state)
            if self.params.simplify:
                setup.simplifySolution()
                short = _states(setup.getSolutionPath(), state)
                own = None if lay is None else torch.as_tensor(lay[i : i + 1])
                if validate_paths(self.scene, [short], self.params.validate_step, own)[0]:
                    found = short  # else OMPL's smoothing left the path touching an obstacle: unsimplified
            paths.append(found)
            reason.append("")
        success = np.array([p is not None for p in paths])
        return PlanResult(success, paths, path_costs(paths), time.perf_counter() - t0, reason)


def _state_of(space: Any, q: np.ndarray) -> Any:
    """A new OMPL state of ``space`` holding configuration ``q``."""
    s = space.allocState()
    for j in range(len(q)):
        s[j] = float(q[j])
    return s


def _states(path: Any, state: Any) -> np.ndarray:
    """An OMPL path's states, (n, dof) float64."""
    return np.array([state(path.getState(i)) for i in range(path.getStateCount())])


def _check_approaches(approaches: list[np.ndarray | None] | None, s64: np.ndarray) -> list[np.ndarray | None]:
    """``approaches`` as a list of B entries (None: none), each (k, dof) float64 from exactly
    its query's start, or a ``ValueError`` that names the first bad one."""
    if approaches is None:
        return [None] * len(s64)
    if len(approaches) != len(s64):
        raise ValueError(f"approaches: {len(approaches)} entries for {len(s64)} queries")
    out: list[np.ndarray | None] = []
    for i, near in enumerate(approaches):
        if near is not None:
            near = np.asarray(near, dtype=np.float64)
            if near.ndim != 2 or near.shape[1] != s64.shape[1] or not len(near):
                raise ValueError(f"approaches[{i}] has shape {near.shape}; expected (k, {s64.shape[1]})")
            if not np.array_equal(near[0], s64[i]):
                raise ValueError(f"approaches[{i}] starts at {near[0]}, not at the query's start {s64[i]}")
        out.append(near)
    return out


def _continue_approach(path: Any, near: np.ndarray, space: Any, state: Any) -> None:
    """Prepend to OMPL's solution ``path`` (which starts at one of the approach's points, each
    a start state of its search) the approach's points before that one, in place."""
    first = state(path.getState(0))
    at = next(k for k in range(len(near)) if np.array_equal(near[k], first))
    for point in near[:at][::-1]:
        path.prepend(_state_of(space, point))
