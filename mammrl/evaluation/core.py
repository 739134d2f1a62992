"""Run planners on one query set, validate every path, take the Table 3 metrics.

Every returned path is validated again here, whatever the planner did: it must start at
exactly the query's start, end at exactly its goal, and every segment must pass
``scene.segment_valid`` at ``validate_step``; a path that fails counts as a failure with the
reason recorded. Costs, roughness and execution time (each path timed within the joints' limits,
``mammrl.trajectory``) are compared over the queries *all* planners solved.

Queries that carry layouts (a scene with randomised obstacles, ``QuerySet.obstacles``) are a
layout sweep: every planner gets each query's layout, every path is validated and timed in
its own layout, and the planners plan in one call each (a per-layout planner's build is
then shared by its layout's queries, :mod:`mammrl.planners.layouts`).
"""

from __future__ import annotations

import csv
import gc
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mammrl.planners import Planner, path_costs, validate_paths
from mammrl.planners.layouts import LayoutScenes
from mammrl.planners.metrics import roughness
from mammrl.problem import QuerySet
from mammrl.scene import Scene
from mammrl.trajectory import TrajectoryError, retime

__all__ = [
    "PAPER_TABLE3",
    "Evaluation",
    "PlannerRecord",
    "evaluate_planners",
    "plan_in_turn",
    "plan_one_at_a_time",
]

# Table 3 of the paper: average path cost (rad), cost percentage of PRM, roughness.
PAPER_TABLE3 = {"prm": (3.4162, 100.0, 0.4153), "td3": (3.3402, 97.8, 0.0437), "sac": (3.0862, 90.3, 0.0206)}


def _execution_time(scene: Scene, path: np.ndarray | None, validate_step: float) -> float:
    """The duration of ``path`` timed within the joints' limits; nan without a path, or when
    its executed motion touches an obstacle that validation's check points stepped over
    (``retime`` checks the motion between its own samples)."""
    if path is None:
        return float("nan")
    try:
        return retime(scene, path, validate_step=validate_step).duration
    except TrajectoryError:
        return float("nan")


def _own_scene(
    scene: Scene, scenes: LayoutScenes | None, lay: Any, i: int, path: np.ndarray | None
) -> tuple[Scene, np.ndarray | None]:
    """Query i's fixed scene and its path there: the scene itself, its layout's scene, or a
    family's cell's own scene with the path on that cell's joints."""
    if lay is None:
        return scene, path
    mask = scene.joint_mask(lay[i : i + 1])
    if mask is None or path is None:
        return scenes[lay[i]], path
    return scenes[lay[i]], path[:, mask[0].cpu().numpy()]


def _mean_over(values: np.ndarray, rows: np.ndarray) -> float:
    return float(np.mean(values[rows])) if rows.any() else float("nan")


@dataclass
class PlannerRecord:
    """One planner's outcome on every query (arrays of length B)."""

    name: str
    success: np.ndarray
    cost: np.ndarray
    roughness: np.ndarray
    time_s: np.ndarray
    paths: list[np.ndarray | None]
    reason: list[str]
    execution_s: np.ndarray  # duration of each path's timed trajectory (nan: no path, or untimed)
    #: per query, who answered (a learned planner with a fallback: "learned", the fallback's
    #: name, or ""; ``PlanResult.planner``); None: the planner does not record it
    answered_by: list[str] | None = None

    @property
    def fallback_answered(self) -> int | None:
        """How many queries the fallback answered (solved, after validation); None: not recorded."""
        if self.answered_by is None:
            return None
        pairs = zip(self.answered_by, self.success, strict=True)
        return int(sum(bool(ok) and who not in ("", "learned") for who, ok in pairs))

    def to_json(self, queries: QuerySet) -> dict:
        rows = []
        for i in range(len(self.success)):
            layout = (
                {} if queries.obstacles is None else {"obstacles": queries.obstacles[i].double().tolist()}
            )
            rows.append(
                {
                    "index": i,
                    "start": queries.start[i].double().tolist(),
                    "goal": queries.goal[i].double().tolist(),
                    **layout,
                    "success": bool(self.success[i]),
                    "cost": float(self.cost[i]) if self.success[i] else None,
                    "roughness": float(self.roughness[i]) if self.success[i] else None,
                    "time_s": float(self.time_s[i]),
                    "reason": self.reason[i],
                    **({} if self.answered_by is None else {"answered_by": self.answered_by[i]}),
                    "execution_s": None if np.isnan(self.execution_s[i]) else float(self.execution_s[i]),
                    "path": None if self.paths[i] is None else self.paths[i].tolist(),
                }
            )
        extra = {} if self.answered_by is None else {"fallback_answered": self.fallback_answered}
        return {"planner": self.name, **extra, "queries": rows}


@dataclass
class Evaluation:
    queries: QuerySet
    records: dict[str, PlannerRecord]
    reference: str | None = None
    baseline: str | None = "prm"
    summary: dict[str, dict[str, float]] = field(default_factory=dict)

    @property
    def common(self) -> np.ndarray:
        """bool (B,): queries every planner solved (the reference included)."""
        return np.all([r.success for r in self.records.values()], axis=0)

    def summarize(self) -> dict[str, dict[str, float]]:
        common = self.common
        # ... and every planner's path there has an execution time
        timed = common & np.all([np.isfinite(r.execution_s) for r in self.records.values()], axis=0)
        base = self.records.get(self.baseline) if self.baseline else None
        ref = self.records.get(self.reference) if self.reference else None
        out = {}
        for name, r in self.records.items():
            cost = _mean_over(r.cost, common)
            row = {
                "success": float(np.mean(r.success)),
                "path_cost": cost,
                "roughness": _mean_over(r.roughness, common),
                "execution_s": _mean_over(r.execution_s, timed),
                "untimed": int(np.isnan(r.execution_s[r.success]).sum()),
                "time_ms_median": float(np.median(r.time_s) * 1e3),
                "common_queries": int(common.sum()),
                "timed_queries": int(timed.sum()),
            }
            if base is not None and common.any():
                row["cost_percent_of_prm"] = 100.0 * cost / float(np.mean(base.cost[common]))
            if ref is not None and common.any():
                row["gap_to_reference_percent"] = 100.0 * float(
                    np.mean(r.cost[common] / ref.cost[common] - 1.0)
                )
            if ref is not None:  # on the queries this planner and the reference both solved
                both = r.success & ref.success
                row["both_with_reference"] = int(both.sum())
                row["cost_over_reference"] = (
                    float(np.mean(r.cost[both]) / np.mean(ref.cost[both])) if both.any() else float("nan")
                )
            row["time_ms_mean"] = float(np.mean(r.time_s) * 1e3)
            out[name] = row
        self.summary = out
        return out

    def fallback_notes(self) -> list[str]:
        """The line under Table 3 saying how often each learned row's fallback answered a query
        (none where no row records it)."""
        counts = {n: r.fallback_answered for n, r in self.records.items() if r.answered_by is not None}
        if not counts:
            return []
        b = len(self.queries)
        parts = [f"{n} {k} of {b} ({100.0 * k / b:.1f}%)" if b else f"{n} {k}" for n, k in counts.items()]
        return ["", "Queries answered by the fallback (no learned rollout valid; OMPL): " + ", ".join(parts)]

    def write(self, out_dir: Path, notes: list[str] = (), paper: bool = True) -> dict[str, Path]:
        """table3.md (``notes`` as lines under it), table3.csv and planner_<name>.json.
        ``paper``: the queries are on the paper's scene, so the paper's Table 3 figures go
        beside ours (otherwise the markdown drops those columns and the csv leaves them empty)."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        summary = self.summary or self.summarize()
        files = {"markdown": out_dir / "table3.md", "csv": out_dir / "table3.csv"}
        notes = [*notes, *self.fallback_notes()]
        files["markdown"].write_text(table3_markdown(summary, len(self.queries), notes, paper))
        cols = ["planner", "success", "path_cost", "cost_percent_of_prm", "roughness", "execution_s"]
        cols += ["untimed", "time_ms_median", "gap_to_reference_percent", "common_queries", "timed_queries"]
        cols += ["paper_path_cost", "paper_cost_percent", "paper_roughness"]
        lines = [cols]
        for name, row in summary.items():
            theirs = PAPER_TABLE3.get(name, (None, None, None)) if paper else (None, None, None)
            values = {
                **row,
                "planner": name,
                "paper_path_cost": theirs[0],
                "paper_cost_percent": theirs[1],
                "paper_roughness": theirs[2],
            }
            lines.append(["" if values.get(c) is None else str(values.get(c)) for c in cols])
        with open(files["csv"], "w", newline="") as f:  # quoted: a sweep group's name has commas
            csv.writer(f).writerows(lines)
        for name, r in self.records.items():
            files[name] = out_dir / f"planner_{name}.json"
            files[name].write_text(json.dumps(r.to_json(self.queries)))
        return files


def table3_markdown(
    summary: dict[str, dict[str, float]], n_queries: int, notes: list[str] = (), paper: bool = True
) -> str:
    """Table 3 in Markdown; ``paper``: with the paper's figures beside ours (only on its scene:
    they are no benchmark for another scene's queries)."""

    def fmt(x, spec):
        return "-" if x is None or (isinstance(x, float) and np.isnan(x)) else format(x, spec)

    head = (
        "| method | success | average path cost (rad) | cost % of PRM | roughness | execution time (s) "
        "| planning time (ms, median) | gap to reference |"
    )
    if paper:
        head += " paper: cost | paper: % | paper: roughness |"
    common = next(iter(summary.values()))["common_queries"] if summary else 0
    title = f"Table 3 on {n_queries} queries (cost, % and roughness: the {common} queries all planners solved"
    timed = next(iter(summary.values())).get("timed_queries", common) if summary else 0
    title += ")" if timed == common else f"; execution time: the {timed} of them whose paths all have one)"
    lines = [title, "", head, "|" + "---|" * (11 if paper else 8)]
    for name, r in summary.items():
        line = (
            f"| {name} | {fmt(r['success'], '.3f')} | {fmt(r['path_cost'], '.4f')} | "
            f"{fmt(r.get('cost_percent_of_prm'), '.1f')} | {fmt(r['roughness'], '.4f')} | "
            f"{fmt(r.get('execution_s'), '.3f')} | "
            f"{fmt(r['time_ms_median'], '.1f')} | {fmt(r.get('gap_to_reference_percent'), '+.1f')}% |"
        )
        if paper:
            theirs = PAPER_TABLE3.get(name, (None, None, None))
            line += f" {fmt(theirs[0], '.4f')} | {fmt(theirs[1], '.1f')} | {fmt(theirs[2], '.4f')} |"
        lines.append(line)
    lines += [
        "",
        "Roughness: the paper's mean squared second derivative, on the path resampled at 101 points of "
        "uniform arc length (s in [0, 1]); the paper's own figures use its waypoint spacing. "
        "Execution time: the duration of the path timed within the joints' velocity and "
        "acceleration limits (mammrl.trajectory.retime, docs/trajectories.md), over the common "
        "queries whose paths all have one.",
        *(
            []
            if paper
            else ["", "The paper's Table 3 is not shown: these queries are not on the paper's scene."]
        ),
        *(["", *notes] if notes else []),
    ]
    untimed = {name: r["untimed"] for name, r in summary.items() if r.get("untimed")}
    if untimed:
        lines += [
            "",
            "Paths that pass validation but whose timed motion touches an obstacle between the "
            "validation's check points (no execution time; mammrl.trajectory): "
            + ", ".join(f"{name} {n}" for name, n in untimed.items()),
        ]
    return "\n".join(lines) + "\n"


def plan_one_at_a_time(
    planner: Planner,
    start: np.ndarray,
    goal: np.ndarray,
    answered: list[str] | None = None,
    obstacles: Any = None,
) -> tuple[list[np.ndarray | None], list[str], list[float]]:
    """Each query (rows of start and goal, and of ``obstacles``, their layouts, if given) in a
    call of its own: the paths, the reasons and each call's wall time in seconds;
    ``answered`` (a list) gets each query's ``PlanResult.planner`` entry where the planner
    records one."""
    return plan_in_turn({"": planner}, start, goal, {"": answered}, obstacles)[""]


def plan_in_turn(
    planners: dict[str, Planner],
    start: np.ndarray,
    goal: np.ndarray,
    answered: dict[str, list[str] | None] | None = None,
    obstacles: Any = None,
) -> dict[str, tuple[list[np.ndarray | None], list[str], list[float]]]:
    """:func:`plan_one_at_a_time` for several planners, each query planned by every planner in
    turn before the next query: a change in the machine's speed during the run (another
    process, a throttled core) falls on every planner alike, so their times compare as ratios.
    The young garbage is collected before each timed call (a full collection would take
    longer than most queries), so that no planner's call pays for another's."""
    answered = answered or {}
    out = {name: ([], [], []) for name in planners}
    for i in range(len(start)):
        own = {} if obstacles is None else {"obstacles": obstacles[i : i + 1]}
        for name, planner in planners.items():
            paths, reason, times = out[name]
            if len(planners) > 1:
                gc.collect(1)
            t0 = time.perf_counter()
            res = planner.plan(start[i : i + 1], goal[i : i + 1], **own)
            times.append(time.perf_counter() - t0)
            paths.append(res.paths[0])
            reason.append(res.reason[0] if res.reason else "")
            if answered.get(name) is not None and getattr(res, "planner", None) is not None:
                answered[name].append(res.planner[0])
    return out


def evaluate_planners(
    planners: dict[str, Planner],
    scene: Scene,
    queries: QuerySet,
    validate_step: float = 0.01,
    reference: str | None = "reference",
    baseline: str | None = "prm",
    batched: bool = False,
    scenes: LayoutScenes | None = None,
) -> Evaluation:
    """Plan every query with every planner, then validate. Queries are planned one at a time
    (each in its own layout, where the queries have layouts), every planner in turn on one
    query before the next (:func:`plan_in_turn`), and timed each; with
    ``batched=True`` in one call per planner, each query's time being the call's time divided by
    the number of queries, or the planner's own per-query account (``PlanResult.query_time_s``).
    ``scenes``: the fixed scenes of a sweep's layouts, shared with the planners that build on
    them."""
    start = queries.start.double().cpu().numpy()
    goal = queries.goal.double().cpu().numpy()
    lay = queries.obstacles
    if lay is not None:
        scenes = scenes or LayoutScenes(scene)
    records = {}
    if not batched:
        who = {name: [] for name in planners}
        in_turn = plan_in_turn(planners, start, goal, who, lay)
    for name, planner in planners.items():
        if batched:
            t0 = time.perf_counter()
            res = planner.plan(start, goal) if lay is None else planner.plan(start, goal, obstacles=lay)
            elapsed = time.perf_counter() - t0
            paths, reason = list(res.paths), list(res.reason) if res.reason else [""] * len(queries)
            own = getattr(res, "query_time_s", None)
            times = list(own) if own is not None else [elapsed / len(queries)] * len(queries)
            answered = getattr(res, "planner", None)
            answered = None if answered is None else list(answered)
        else:
            (paths, reason, times), answered = in_turn[name], who[name]
            answered = answered if len(answered) == len(queries) else None
        if getattr(planner, "fallback", None) is None:  # only a planner with a fallback reports it
            answered = None
        ok = validate_paths(scene, paths, validate_step, lay)
        for i, p in enumerate(paths):
            if p is None:
                continue
            exact = np.array_equal(p[0], start[i]) and np.array_equal(p[-1], goal[i])
            if not ok[i] or not exact:
                reason[i] = (
                    "returned path failed validation"
                    if exact
                    else "path does not join start and goal exactly"
                )
                ok[i], paths[i] = False, None
                if answered is not None:
                    answered[i] = ""
        rough = np.array([roughness(p) if p is not None else np.nan for p in paths])
        execution = np.array(
            [
                _execution_time(*_own_scene(scene, scenes, lay, i, p), validate_step)
                for i, p in enumerate(paths)
            ]
        )
        records[name] = PlannerRecord(
            name, ok, path_costs(paths), rough, np.array(times), paths, reason, execution, answered
        )
    ev = Evaluation(
        queries,
        records,
        reference if reference in records else None,
        baseline if baseline in records else None,
    )
    ev.summarize()
    return ev
