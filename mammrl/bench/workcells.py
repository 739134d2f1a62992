"""One network for every workcell: a family's run, planned zero-shot on the shipped cells and on
held-out cells of the family, against RRT-Connect on the same queries.

Per scene, the same queries (its evaluation stream, as ``python -m mammrl.evaluate`` draws
them) for two planners: the run with the evaluation's procedure as a user's planner has it
(``conf/evaluate.yaml``: 8 attempts; its paths shortcut; then RRT-Connect for 1 s on what no
rollout solves), and RRT-Connect with
simplification alone (1 s); "learned alone" counts the queries a learned rollout answered. Each query is
planned alone and timed; every path is validated in its own cell. The columns: success, the
mean cost over the queries that the run and RRT-Connect both solved, and the median planning
time per query. The held-out cells (``--cells`` of them, ``--per-cell`` queries each) are
drawn by the family's sampler from the evaluation stream; their rows also give the success
per arm count. Every cell, shipped, a layout or held out, is planned in its own scene
(``PolicyPlanner.from_run(run, scene=...)``, as a user plans a cell): the kernel then computes
the network, its boxes' tokens encoded once per cell. ``--own SCENE=RUN`` adds a shipped fixed
cell's own run (trained on it alone), planned on the same queries with the same procedure: the
issue's time target compares the family's median with it.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import sys
from pathlib import Path

import numpy as np
import torch

from mammrl.bench.common import check_counts, print_table

__all__ = ["SHIPPED", "run"]

#: the shipped cells of the paper's arm, every one a member of the family
SHIPPED = ("dual_arm", "dual_arm_layouts", "triple_arm", "quad_arm", "hex_arm")


def _planners(run_dir: Path, scene_cfg: dict | None, own_run: str | None = None) -> dict:
    """The run with the evaluation's procedure (a user's planner: shortcut, fallback),
    RRT-Connect, and ``own_run`` (the scene's own fixed-cell run) with the same procedure."""
    from mammrl.planners import PolicyPlanner
    from mammrl.planners.factory import make_ompl
    from mammrl.problem.procedure import CONFIG_KEYS, configured

    procedure = configured().as_options(CONFIG_KEYS)
    procedure.pop("action_noise")  # null in the evaluation: each run's own
    learned = PolicyPlanner.from_run(run_dir, scene=scene_cfg, **procedure)
    planners = {
        "learned + fallback": learned,
        "rrt_connect": make_ompl(learned.scene, {"planner": "rrt_connect"}),
    }
    if own_run is not None:
        own = PolicyPlanner.from_run(own_run, **procedure)
        if own.scene.spec != learned.scene.spec:
            raise ValueError(
                f"--own {own_run}: trained on scene {own.scene.name!r}, not {learned.scene.name!r}"
            )
        planners[OWN] = own
    return planners


#: the row of a scene's own fixed-cell run (``--own``)
OWN = "own run"


def _records(planners: dict, queries, step: float) -> tuple:
    """The run's, RRT-Connect's and (if planned) the own run's records (``PlannerRecord``) on
    ``queries``."""
    from mammrl.evaluation.core import evaluate_planners

    ev = evaluate_planners(
        planners, planners["learned + fallback"].scene, queries, step, reference=None, baseline=None
    )
    return tuple(ev.records[name] for name in planners)


def _joined(records: list):
    """One planner's records over several query sets, as one record."""
    from mammrl.evaluation.core import PlannerRecord

    def join(values: list):
        if isinstance(values[0], np.ndarray):
            return np.concatenate(values)
        if isinstance(values[0], list):
            return [v for vs in values for v in vs]
        return values[0]

    fields = dataclasses.fields(PlannerRecord)
    return PlannerRecord(**{f.name: join([getattr(r, f.name) for r in records]) for f in fields})


def _alone(record) -> np.ndarray:
    """The network alone: the queries a learned rollout answered (the fallback took the others)."""
    return record.success & (np.array(record.answered_by) == "learned")


def _rows(label: str, key: str, full, rrt, *rest, counts: np.ndarray | None = None) -> tuple[list, dict]:
    """The table's rows (labelled ``label``) and figures (``key/planner/success``, and
    ``key/planner/median_ms``); ``rest``: the own run's record, if planned."""
    outcomes = {
        "learned + fallback": (full.success, full.cost, full.time_s),
        "learned alone": (_alone(full), full.cost, None),
        "rrt_connect": (rrt.success, rrt.cost, rrt.time_s),
    }
    for own in rest:
        outcomes[OWN] = (own.success, own.cost, own.time_s)
        outcomes[f"{OWN} alone"] = (_alone(own), own.cost, None)
    rows, figures = [], {}
    groups = [("all", np.ones(len(full.success), dtype=bool))]
    if counts is not None:
        groups += [(f"{m} arms", counts == m) for m in sorted(set(counts.tolist()))]
    for group, mine in groups:
        for name, (success, cost, time_s) in outcomes.items():
            both = mine & success & rrt.success
            rows.append(
                [
                    label if group == "all" else "",
                    group,
                    str(int(mine.sum())),
                    name,
                    f"{success[mine].mean():.3f}",
                    f"{cost[both].mean():.4f}" if both.any() else "-",
                    f"{rrt.cost[both].mean():.4f}" if both.any() and name != "rrt_connect" else "-",
                    "-" if time_s is None else f"{np.median(time_s[mine]) * 1e3:.1f}",
                ]
            )
            if group == "all":
                figures[f"{key}/{name}/success"] = float(success.mean())
                if time_s is not None:
                    figures[f"{key}/{name}/median_ms"] = float(np.median(time_s) * 1e3)
    return rows, figures


def run(
    run_dir: str | Path,
    scenes: tuple[str, ...] = SHIPPED,
    queries: int = 1000,
    cells: int = 100,
    per_cell: int = 10,
    seed: int = 0,
    step: float = 0.01,
    own: dict[str, str] | None = None,
) -> dict[str, float]:
    """Print a table per scene as it is done; return each scene's success and median time per
    planner (``scene/planner/success``, ``scene/planner/median_ms``). ``own``: per shipped
    fixed cell, its own run (trained on that cell alone), planned on the same queries with the
    same procedure: the family's time and cost against the run that knows only that cell."""
    from mammrl.agents.checkpoint import checkpoint_path, load_checkpoint
    from mammrl.envs import EnvConfig
    from mammrl.problem import make_query_set
    from mammrl.scene import load_scene_config, load_scene_spec, scene_from_config

    check_counts(options=False, queries=queries, cells=cells, per_cell=per_cell)
    own = dict(own or {})
    for name in own:
        if name not in scenes or load_scene_spec(name).randomised:
            raise ValueError(
                f"--own {name}=...: expected one of the benchmarked fixed cells "
                f"{[n for n in scenes if not load_scene_spec(n).randomised]}"
            )
    run_dir = Path(run_dir)
    trained = load_checkpoint(checkpoint_path(run_dir))["config"]["scene"]
    if "cell" not in trained:
        raise ValueError(f"run {run_dir} trained on scene {trained['name']!r}, not a family of cells")
    tol = EnvConfig.from_file().goal_tolerance
    header = ["scene", "arms", "queries", "planner", "success", "mean cost (both solved)", "RRT-Connect's"]
    header.append("ms/query (median)")
    figures: dict[str, float] = {}

    def table(label: str, records: tuple, counts, key: str | None = None) -> None:  # printed as each is done
        got, figs = _rows(label, key or label, *records, counts=counts)
        title = f"one network for every workcell: {run_dir} zero-shot on {label}, against RRT-Connect (1 s)"
        print_table(title, torch.device("cpu"), header, got)
        sys.stdout.flush()
        figures.update(figs)

    template = scene_from_config(trained)  # the family's template, as the run's planner builds it
    held_out = make_query_set(template, cells * per_cell, seed, tol, per_layout=per_cell)
    records, counts = _held_out_records(run_dir, template, held_out, step)
    table(f"held-out cells ({cells})", records, counts)
    for name in scenes:
        if load_scene_spec(name).randomised:  # each drawn layout is a cell of its own
            records = _layout_records(name, run_dir, queries, seed, tol, step)
            table(f"{name} ({queries // 10} layouts)", records, None, key=name)
            continue
        planners = _planners(run_dir, load_scene_config(name), own.get(name))
        scene = planners["learned + fallback"].scene
        table(name, _records(planners, make_query_set(scene, queries, seed, tol, per_layout=10), step), None)
    return figures


def _fixed_config(data: dict, layout: np.ndarray, rows: list[int], name: str) -> dict:
    """A scene config (``data``) with its drawn obstacles (``rows``, in layout order) fixed at
    ``layout`` (K, 9): centre, size, rpy."""
    out = copy.deepcopy(data)
    out["name"] = name
    for row, i in enumerate(rows):
        o = out["obstacles"][i]
        o.pop("random", None)
        o["center"], o["size"], o["rpy"] = (layout[row, a:b].tolist() for a, b in ((0, 3), (3, 6), (6, 9)))
    return out


def _cells_records(run_dir: Path, cells: list[tuple], step: float) -> tuple:
    """Each cell (its scene, as ``PolicyPlanner.from_run`` takes it, and its queries) planned
    in its own scene, by the run and by RRT-Connect: their records over all the cells."""
    per_cell = [_records(_planners(run_dir, scene), queries, step) for scene, queries in cells]
    return tuple(_joined(list(r)) for r in zip(*per_cell, strict=True))


def _layout_records(name: str, run_dir: Path, queries: int, seed: int, tol: float, step: float) -> tuple:
    """A layout scene's held-out queries (10 per layout, as the evaluation draws them), each
    layout planned as the fixed cell it is."""
    from mammrl.problem import QuerySet, make_query_set
    from mammrl.scene import load_scene, load_scene_config

    if queries % 10:
        raise ValueError(f"queries={queries} is invalid on {name}: 10 per layout, so a multiple of 10")
    scene, data = load_scene(name), load_scene_config(name)
    qs = make_query_set(scene, queries, seed, tol, per_layout=10)
    lay = qs.obstacles.cpu().numpy()
    cells = []
    for j, first in enumerate(range(0, queries, 10)):
        cell = _fixed_config(data, lay[first], scene.spec.randomised, f"{name}_layout{j}")
        mine = slice(first, first + 10)
        cells.append((cell, QuerySet(qs.start[mine], qs.goal[mine], seed, cell["name"])))
    return _cells_records(run_dir, cells, step)


def _held_out_records(run_dir: Path, template, queries, step: float) -> tuple[tuple, np.ndarray]:
    """The held-out cells' queries (drawn on the family's template), each cell planned in its
    own scene (its spec, as a user's ``load_scene(path)`` gives it) on its own joints: what a
    user of the run does with a cell it never saw. Returns the records and, in their order,
    each query's number of arms."""
    from mammrl.planners.layouts import layout_groups
    from mammrl.problem import QuerySet

    cells, counts = [], []
    for j, (rows, idx) in enumerate(layout_groups(queries.obstacles)):
        spec = template.cells.decode(rows, name=f"held_out{j}")
        joints = template.cells.joint_mask(torch.as_tensor(rows)[None])[0]
        own = QuerySet(queries.start[idx][:, joints], queries.goal[idx][:, joints], queries.seed, spec.name)
        cells.append((spec, own))
        counts += [len(spec.arms)] * len(idx)
    return _cells_records(run_dir, cells, step), np.array(counts)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench workcells", description=__doc__)
    p.add_argument("--run", required=True, help="a run trained on a family (scene=workcells)")
    p.add_argument("--scenes", default=",".join(SHIPPED), help="shipped cells, comma-separated")
    p.add_argument("--queries", type=int, default=1000, help="per shipped cell")
    p.add_argument("--cells", type=int, default=100, help="held-out cells of the family")
    p.add_argument("--per-cell", type=int, default=10, help="queries per held-out cell")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--own",
        default="",
        help="SCENE=RUN,...: a shipped fixed cell's own run, planned on the same queries (time and cost)",
    )
    a = p.parse_args(argv)
    check_counts(queries=a.queries, cells=a.cells, per_cell=a.per_cell)
    scenes = tuple(s for s in a.scenes.split(",") if s)
    own = {}
    for item in (i for i in a.own.split(",") if i):
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--own {item!r}: expected SCENE=RUN")
        own[name] = path
    run(a.run, scenes, a.queries, a.cells, a.per_cell, a.seed, own=own)
