"""The baselines among moving obstacles: OMPL's RRT-Connect in space-time, and a static plan timed.

:class:`SpaceTimePlanner` plans in OMPL's ``SpaceTimeStateSpace`` (the joint space times
[0, ``horizon``] seconds) with OMPL's RRT-Connect or RRT. A state (q, t) is valid when q is
free of the obstacles where they are at t; a motion (q1, t1) -> (q2, t2) is valid when it goes
forward in time, no faster than the joints' limits allow for a rest-to-rest move
(:func:`~mammrl.scene.spacetime.min_move_time`), and free at every instant of its interval
(:func:`~mammrl.scene.spacetime.moving_segments_valid`, the check the timed MDP's steps take).
The goal is the goal configuration at any arrival time: goal states every ``arrival_step``
seconds from the earliest arrival a straight move allows, earliest first, which is the order
RRT-Connect's goal tree takes them in. OMPL's simplification then shortens the path, kept
only if every move passes the same checks again.

:class:`StaticTimedPlanner` is the naive baseline: OMPL's RRT-Connect (the project's
:class:`~mammrl.planners.ompl.OMPLPlanner`) among the obstacles where they are at t = 0, each
move then timed at its shortest rest-to-rest time and executed among the moving obstacles; a
plan that meets an obstacle on the way is a failure, counted in ``collided``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from mammrl.planners.ompl import OMPLPlanner, _import_ompl, joint_space, positive
from mammrl.planners.result import TimedPlanResult, path_costs
from mammrl.problem.queries import check_plan_inputs
from mammrl.scene import Scene
from mammrl.scene.spacetime import min_move_time, moving_segments_valid

__all__ = ["SpaceTimeParams", "SpaceTimePlanner", "StaticTimedPlanner", "timed_path_valid"]

_PLANNERS = {"rrt_connect": "RRTConnect", "rrt": "RRT"}


def _moving(scene: Scene) -> None:
    if not scene.has_motion:
        raise ValueError(f"scene {scene.name!r} has no moving obstacle: plan it with OMPLPlanner")


def timed_path_valid(
    scene: Scene, path: np.ndarray, times: np.ndarray, phase: Any, step: float, layout: Any = None
) -> bool:
    """A timed path (L, dof) at ``times`` (L,) s is executable and free: times increase, every
    move takes at least its shortest rest-to-rest time, and each is free at every instant."""
    dt = np.diff(times)
    if len(path) < 2:
        return True
    if not (dt > 0).all() or (dt < min_move_time(scene, path[:-1], path[1:]) - 1e-9).any():
        return False
    return bool(
        moving_segments_valid(scene, path[:-1], path[1:], times[:-1], times[1:], phase, step, layout).all()
    )


@dataclass(frozen=True)
class SpaceTimeParams:
    planner: str = "rrt_connect"
    time_limit: float = 1.0  # seconds per query
    horizon: float = 60.0  # the latest arrival planned for, seconds
    arrival_step: float = 0.5  # the arrival times tried: this * (1, 2, 4, ...) s after the earliest
    range: float = 2.0  # the trees' longest extension in SpaceTimeStateSpace's distance
    simplify: bool = True
    validate_step: float = 0.01
    seed: int = 0

    def __post_init__(self):
        if self.planner not in _PLANNERS:
            raise ValueError(f"planner={self.planner!r} is unknown; expected one of {list(_PLANNERS)}")
        for name in ("time_limit", "horizon", "arrival_step", "range", "validate_step"):
            if not positive(getattr(self, name)):
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid; expected a positive number")


class SpaceTimePlanner:
    """``SpaceTimePlanner(scene).plan(start, goal, obstacles, phase=...)``: one OMPL problem in
    space-time per query (module docstring)."""

    def __init__(self, scene: Scene, **params: Any):
        _moving(scene)
        self.params = SpaceTimeParams(**{k: v for k, v in params.items() if v is not None})
        self.scene = scene
        self._base, self._geometric, self._util = _import_ompl()
        self._util.setLogLevel(self._util.LogLevel.LOG_WARN)
        self._seeder = OMPLPlanner(scene, seed=self.params.seed)

    def plan(
        self, start: Any, goal: Any, obstacles: Any = None, allow_outside: bool = False, phase: Any = None
    ) -> TimedPlanResult:
        """Plan B queries from t = 0 with the moving obstacles at phases ``phase`` ((K,) or (B, K))
        and the other rows ``obstacles``' (as for every planner)."""
        t0 = time.perf_counter()
        checked = check_plan_inputs(self.scene, start, goal, obstacles, allow_outside)
        s64, g64 = checked.start64, checked.goal64
        n = len(s64)
        ph = self.scene.layouts.phases(phase, n)
        lay = None if obstacles is None else checked.obstacles.cpu().numpy()
        paths: list[np.ndarray | None] = []
        times: list[np.ndarray | None] = []
        reason: list[str] = []
        query_time = np.zeros(n)
        for i in range(n):
            q_t0 = time.perf_counter()
            self._seeder._seed()
            got = self._one(s64[i], g64[i], ph[i], None if lay is None else lay[i])
            query_time[i] = time.perf_counter() - q_t0
            paths.append(None if got is None or isinstance(got, str) else got[0])
            times.append(None if got is None or isinstance(got, str) else got[1])
            reason.append(got if isinstance(got, str) else "")
        success = np.array([p is not None for p in paths])
        return TimedPlanResult(
            success, paths, path_costs(paths), time.perf_counter() - t0, reason,
            query_time_s=query_time, times=times, collided=np.zeros(n, dtype=bool),
        )  # fmt: skip

    def arrivals(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The arrival times tried, in order: ``arrival_step`` * (1, 2, 4, ...) s after the
        earliest a straight move at the joints' limits allows (which that move alone meets),
        up to ``horizon``."""
        earliest = float(min_move_time(self.scene, start, goal)[0])
        later = self.params.arrival_step * 2.0 ** np.arange(32)
        return earliest + later[earliest + later <= self.params.horizon]

    def _one(self, start: np.ndarray, goal: np.ndarray, phase: np.ndarray, layout: np.ndarray | None):
        """(path, times) of one query, or the reason it failed: one RRT-Connect problem per
        arrival time, each in space-time up to that time with the goal at it, earliest first;
        they share the query's time limit, each later one with twice the time of the one
        before (an iterative deepening over the arrival time: the earliest arrivals are
        tried first and cheaply)."""
        p = self.params
        arrivals = self.arrivals(start, goal)
        if not len(arrivals):
            return f"the goal is farther than the {p.horizon:g} s horizon at the joint limits"
        episode = self.scene.layouts.episode(phase, layout)
        slices = p.time_limit * 2.0 ** np.arange(len(arrivals)) / (2.0 ** len(arrivals) - 1)
        for arrival, seconds in zip(arrivals, slices, strict=True):  # each later one twice as long
            found = self._solve(start, goal, float(arrival), episode, float(seconds))
            for path, times in found:  # OMPL's simplification first, kept where it passes
                moving = np.flatnonzero(~np.all(path == goal, axis=1))
                end = moving[-1] + 2  # waiting at the goal after arriving is not part of the plan
                if timed_path_valid(self.scene, path[:end], times[:end], phase, p.validate_step, layout):
                    return path[:end], times[:end]
        return f"{p.planner} in space-time: no exact solution by {arrivals[-1]:.3g} s in {p.time_limit:g} s"

    def _solve(self, start, goal, arrival: float, episode, seconds: float):
        """RRT-Connect from (start, 0) to (goal, arrival) in [0, arrival] s: its paths (path,
        times), simplified first; none without a solution."""
        ob, og = self._base, self._geometric
        scene, p, dof = self.scene, self.params, self.scene.dof
        joints = joint_space(ob, scene)
        v_max = float(scene.velocity_limits.min()) / 2  # a rest-to-rest move's mean speed at the limit
        space = ob.SpaceTimeStateSpace(joints, v_max, 0.5)
        space.setTimeBounds(0.0, arrival)
        setup = og.SimpleSetup(space)
        checker, step = scene.compiled, p.validate_step

        def unpack(s) -> tuple[np.ndarray, float]:
            return np.array([s[0][j] for j in range(dof)]), float(s[1].position)

        def valid(s) -> bool:
            q, t = unpack(s)
            return bool(checker.is_valid(q, episode(t)))

        class Motion(ob.MotionValidator):
            def checkMotion(self, s1, s2):  # noqa: N802 - OMPL's name
                (a, ta), (b, tb) = unpack(s1), unpack(s2)
                if tb <= ta or tb - ta < min_move_time(scene, a, b)[0]:
                    return False
                return bool(moving_segments_valid(scene, a, b, ta, tb, max_step=step, episode=episode)[0])

        setup.setStateValidityChecker(valid)
        si = setup.getSpaceInformation()
        motion = Motion(si)
        si.setMotionValidator(motion)
        planner = getattr(og, _PLANNERS[p.planner])(si)
        planner.setRange(p.range)
        setup.setPlanner(planner)

        def state(q: np.ndarray, t: float):
            s = space.allocState()
            for j in range(dof):
                s[0][j] = float(q[j])
            s[1].position = float(t)
            return s

        setup.setStartAndGoalStates(state(start, 0.0), state(goal, arrival))
        setup.solve(seconds)
        if not setup.haveExactSolutionPath():
            return []

        def read():
            path = setup.getSolutionPath()
            states = [unpack(path.getState(i)) for i in range(path.getStateCount())]
            return np.stack([q for q, _ in states]), np.array([t for _, t in states])

        found = [read()]
        if p.simplify:
            setup.simplifySolution()
            found.insert(0, read())
        return found


class StaticTimedPlanner:
    """The naive baseline (module docstring): RRT-Connect among the obstacles at t = 0, timed
    and executed among the moving obstacles."""

    def __init__(self, scene: Scene, validate_step: float = 0.01, seed: int = 0, **ompl: Any):
        _moving(scene)
        self.scene, self.step = scene, float(validate_step)
        self.ompl = OMPLPlanner(scene, validate_step=validate_step, seed=seed, **ompl)

    def plan(
        self, start: Any, goal: Any, obstacles: Any = None, allow_outside: bool = False, phase: Any = None
    ) -> TimedPlanResult:
        t0 = time.perf_counter()
        checked = check_plan_inputs(self.scene, start, goal, obstacles, allow_outside)
        n = len(checked.start64)
        ph = self.scene.layouts.phases(phase, n)
        lay = None if obstacles is None else checked.obstacles.cpu().numpy()
        at_zero = self.scene.obstacles_at(np.zeros(n), ph, lay)
        planned = self.ompl.plan(checked.start64, checked.goal64, at_zero)
        paths: list[np.ndarray | None] = []
        times: list[np.ndarray | None] = []
        reason = list(planned.reason)
        collided = np.zeros(n, dtype=bool)
        for i, path in enumerate(planned.paths):
            if path is None:
                paths.append(None)
                times.append(None)
                continue
            when = np.concatenate([[0.0], np.cumsum(min_move_time(self.scene, path[:-1], path[1:]))])
            if timed_path_valid(self.scene, path, when, ph[i], self.step, None if lay is None else lay[i]):
                paths.append(path)
                times.append(when)
            else:
                paths.append(None)
                times.append(None)
                collided[i] = True
                reason[i] = "the static plan meets a moving obstacle when executed"
        success = np.array([p is not None for p in paths])
        return TimedPlanResult(
            success, paths, path_costs(paths), time.perf_counter() - t0, reason,
            times=times, collided=collided,
        )  # fmt: skip
