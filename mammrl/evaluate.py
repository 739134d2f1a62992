"""``python -m mammrl.evaluate runs.sac=RUN [runs.td3=RUN ...]``: Table 3 and the figures.

Plans one query set with every trained run, PRM and the near-optimal reference, validates
every path, and writes ``table3.md``, ``table3.csv``, ``planner_<name>.json`` (every
query's start, goal, success, cost, roughness, time and waypoints) and the PNG figures to
the Hydra run directory (``conf/evaluate.yaml``).

On a scene with randomised obstacles (``scene=dual_arm_layouts``) it is a layout sweep
(docs/layouts.md): ``queries.num`` queries over held-out layouts, ``queries.per_layout``
each; PRM and the reference are rebuilt per layout (their build time shared by its
queries), a run trained on one fixed layout of the same arms plans in every query's layout
(blind to it; it is also timed on its own scene), and ``layouts.md`` and
``fig_layouts.png`` are written beside Table 3.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "disable")

from pathlib import Path  # noqa: E402

import hydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

from mammrl.cli import error_status, hydra_command  # noqa: E402
from mammrl.paths import hydra_config_path  # noqa: E402

__all__ = ["check_inputs", "run_evaluation"]


def _is_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def check_inputs(cfg: DictConfig) -> dict[str, Path]:
    """Check what the evaluation reads before anything is planned or written, and return its
    runs (name -> path: ``runs.<name>`` and a sweep's finished jobs).

    ``queries.num`` and ``queries.per_layout`` are integers >= 1 (a count of 0 would make a
    Table 3 of nothing), ``workers`` >= 1, ``figures.paths`` >= 0, ``validate_step`` a positive
    number; every run exists, and a run directory holds the ``metrics.csv`` its training
    figures are drawn from (a checkpoint file has none and draws none). Raises ``ValueError``
    or ``FileNotFoundError`` naming the key and the value."""
    import math

    counts = {"queries.num": (cfg.queries.num, 1), "queries.per_layout": (cfg.queries.per_layout, 1)}
    counts |= {"queries.seed": (cfg.queries.seed, None), "workers": (cfg.workers, 1)}
    counts["figures.paths"] = (cfg.figures.paths, 0)
    for key, (value, low) in counts.items():
        if not _is_int(value) or (low is not None and value < low):
            expected = "an integer" if low is None else f"an integer >= {low}"
            raise ValueError(f"{key}={value!r} is invalid; expected {expected}")
    step = cfg.validate_step
    if isinstance(step, bool) or not isinstance(step, int | float) or not (math.isfinite(step) and step > 0):
        raise ValueError(f"validate_step={step!r} is invalid; expected a positive number (rad)")
    runs = {str(name): Path(str(run)) for name, run in (cfg.runs or {}).items() if run}
    for name, run in runs.items():
        if not run.exists():
            raise FileNotFoundError(f"runs.{name}={str(run)!r} does not exist; expected a run directory")
        if run.is_dir() and not (run / "metrics.csv").is_file():
            raise FileNotFoundError(
                f"runs.{name}={str(run)!r} has no metrics.csv (the training figures read it); "
                "expected the directory of a training run"
            )
    if cfg.get("sweep"):
        runs.update(sweep_runs(Path(cfg.sweep)))
    return runs


def run_evaluation(cfg: DictConfig, out_dir: Path):
    """Plan ``cfg``'s queries with every planner, write Table 3 and the figures into ``out_dir``;
    returns the :class:`~mammrl.evaluation.core.Evaluation` and the files written. Every input
    is checked first (:func:`check_inputs`): bad input writes nothing."""
    runs = check_inputs(cfg)  # before the imports below, and anything planned or written
    from mammrl.envs import EnvConfig
    from mammrl.evaluation.core import evaluate_planners
    from mammrl.evaluation.figures import cost_figures, learning_curves, path_figure, training_figure
    from mammrl.planners import PolicyPlanner
    from mammrl.planners.layouts import LayoutScenes, PerLayoutPlanner
    from mammrl.planners.registry import REGISTRY, baseline_rows, get
    from mammrl.problem import QuerySet, make_query_set
    from mammrl.problem.procedure import given_options
    from mammrl.runtime import tune_malloc
    from mammrl.scene import load_scene_spec, scene_from_config

    tune_malloc()
    out_dir = Path(out_dir)
    # a family's config (scene=workcells): its template, each query in a held-out cell
    scene = scene_from_config(
        OmegaConf.to_container(cfg.scene, resolve=True), source="the evaluation's scene"
    )
    tol = EnvConfig.from_file().goal_tolerance
    if cfg.queries.file:
        queries = QuerySet.load(cfg.queries.file, scene)
    else:
        queries = make_query_set(
            scene, int(cfg.queries.num), int(cfg.queries.seed), tol, per_layout=int(cfg.queries.per_layout)
        )
    sweep = queries.obstacles is not None
    scenes = LayoutScenes(scene) if sweep else None

    def per_layout(make):  # a planner that builds on one workcell: rebuilt per layout of a sweep
        return PerLayoutPlanner(scene, make, scenes, int(cfg.workers)) if sweep else make(scene)

    def section(name: str) -> dict:
        out = OmegaConf.to_container(cfg[name], resolve=True)
        if out.get("lazy", False) is None:  # a roadmap rebuilt per layout is lazy by default
            out["lazy"] = sweep
        return out

    fixed: dict[str, PolicyPlanner] = {}  # runs of one fixed layout, planning in a sweep's layouts
    planners = {}
    learned = get("learned")
    for name, run in runs.items():
        other_scene = cfg.scene if cfg.get("transfer") else None
        # the evaluation's procedure measures the policy's own paths: shortcut only in the +shortcut rows
        own = {"run": run, "scene": other_scene, "shortcut": False, **given_options(cfg)}
        planner = learned.make(scene, own)
        if sweep and planner.scene.layouts is None and _same_arms(planner.scene.spec, scene.spec):
            fixed[name] = planner  # its policy ignores the layout; its moves are checked in it
            planner = planner.variant(scene)
        if planner.scene.spec != scene.spec:
            raise ValueError(_scene_mismatch(name, run, planner.scene.spec, scene.spec))
        planners[name] = planner
        if cfg.get("shortcut"):
            planners[f"{name}+shortcut"] = planner.variant(shortcut=True)  # the same actor, paths shortcut
    kinds = dict.fromkeys(planners, learned.kind)  # row -> its registry entry's kind
    # every baseline of the registry, from its section of the config (factories as partials:
    # a sweep's workers rebuild them)
    sections = {n: section(n) for n, entry in REGISTRY.items() if entry.kind != "learned" and n in cfg}
    for row, entry, given in baseline_rows(sections, validate_step=cfg.validate_step):
        planners[row] = per_layout(entry.factory(given, cfg.cache_dir))
        kinds[row] = entry.kind
    if not planners:
        raise ValueError(
            "no planners to evaluate: give runs.<name>=<run dir> and/or keep prm/reference enabled"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    # layouts: one call per planner, so that a planner of fixed workcells builds each layout once
    batched = bool(cfg.queries.batched) or queries.obstacles is not None
    ev = evaluate_planners(planners, scene, queries, float(cfg.validate_step), batched=batched, scenes=scenes)
    procedures = [
        f"- {name}: " + ", ".join(f"{k}={v}" for k, v in p.options.items())
        for name, p in planners.items()
        if isinstance(p, PolicyPlanner)
    ]
    paper = scene.spec == load_scene_spec("dual_arm")  # the paper's figures, on its scene only
    notes = ["Learned planners' procedures (mammrl.planners.policy):", "", *procedures]
    files = ev.write(out_dir, notes, paper=paper)
    arms = list(scene.spec.arm_slices().values())
    common = [int(i) for i in ev.common.nonzero()[0][: int(cfg.figures.paths)]]
    files["fig11"] = path_figure(ev.records, arms, out_dir / "fig11_paths.png", common)
    for p in cost_figures(ev.records, out_dir):
        files[p.stem] = p
    if sweep:
        files.update(_layout_outputs(cfg, ev, scene, fixed, out_dir, procedures, kinds))
    runs = {name: run for name, run in runs.items() if run.is_dir()}
    if runs:
        first = next(iter(runs.values()))
        files["fig6_7"] = training_figure(first, out_dir / "fig6_7_training.png")
        files["fig8"] = learning_curves(runs, out_dir / "fig8_learning_curves.png")
    files["config"] = out_dir / "config.yaml"  # what was evaluated (mammrl.bench scaling reads it)
    files["config"].write_text(OmegaConf.to_yaml(cfg, resolve=True))
    _log_to_tracker(cfg, out_dir, ev, files)
    print(files["markdown"].read_text())
    return ev, files


def _scene_mismatch(name: str, run: Path, trained, wanted) -> str:
    """Why run ``name`` cannot plan on the evaluation's scene: another scene, or the same name
    with other geometry, and then what differs (the first few values, the run's first)."""
    from mammrl.scene import scene_differences

    hint = "(transfer=true plans with its weights on this scene, for network.arch=arms)"
    if trained.name != wanted.name:
        return f"run {name} ({run}) was trained on scene {trained.name!r}, not {wanted.name!r} {hint}"
    diff = scene_differences(trained, wanted, ("the run's", "the evaluation's"))
    more = f"; and {len(diff) - 3} more" if len(diff) > 3 else ""
    return (
        f"run {name} ({run}) was trained on another geometry of scene {wanted.name!r} "
        f"(the run's vs the evaluation's: {'; '.join(diff[:3])}{more}) {hint}"
    )


def _same_arms(a, b) -> bool:
    """Whether two scenes have the same arms (types and poses): a policy of one plans in the other."""
    return a.arms == b.arms and a.arm_types == b.arm_types


def _layout_outputs(
    cfg: DictConfig, ev, scene, fixed: dict, out_dir: Path, procedures: list[str], kinds: dict[str, str]
) -> dict[str, Path]:
    """A layout sweep's table and figure (of the rows whose ``kinds`` is "learned"); each
    fixed-layout run is also timed on its own scene (as many queries, batched): the planning
    time a layout-conditioned policy compares with."""
    from mammrl.envs import EnvConfig
    from mammrl.evaluation.core import evaluate_planners
    from mammrl.evaluation.layouts import layout_figure, layout_table
    from mammrl.problem import make_query_set

    extra = {}
    for name, planner in fixed.items():
        own = make_query_set(
            planner.scene, len(ev.queries), int(cfg.queries.seed), EnvConfig.from_file().goal_tolerance
        )
        label = f"{name} on its own scene ({planner.scene.name})"
        timed = {label: planner}
        if cfg.get("shortcut"):  # the same procedure as the sweep's +shortcut rows
            timed[f"{name}+shortcut on its own scene ({planner.scene.name})"] = planner.variant(shortcut=True)
        res = evaluate_planners(timed, planner.scene, own, float(cfg.validate_step), batched=True)
        extra.update(res.summary)
    notes = [
        "Time per query: one call per planner over all queries; PRM and the reference are rebuilt "
        "per layout, each query carrying its share of its layout's roadmap build.",
        "",
        *procedures,
    ]
    files = layout_table(ev, out_dir, extra, notes)
    learned = [n for n in ev.records if kinds[n] == "learned"]
    if scene.cells is not None:  # a family's cells: per arm count, not per post position
        from mammrl.evaluation.workcells import cell_table

        files.update(cell_table(ev, scene, out_dir))
        print(files["cells_md"].read_text())
    elif learned:
        files["fig_layouts"] = layout_figure(ev, out_dir / "fig_layouts.png", learned)
    print(files["layouts_md"].read_text())
    return files


def sweep_runs(sweep_dir: Path) -> dict[str, Path]:
    """Every finished job of a sweep, named ``<group>-seed<seed>`` (mammrl.evaluation.sweep):
    the names ``mammrl.report`` reads back from ``table3.csv``."""
    from mammrl.evaluation.sweep import find_jobs

    runs = {job.name: job.path for job in find_jobs(sweep_dir) if job.status == "finished"}
    if not runs:
        raise ValueError(f"sweep {str(sweep_dir)!r} has no finished jobs (directories with done.json)")
    return runs


def _log_to_tracker(cfg: DictConfig, out_dir: Path, ev, files: dict[str, Path]) -> None:
    """Table 3 as a table and every figure as an image, to wandb (offline by default)."""
    logger_cfg = dict(cfg.get("logger") or {})
    if logger_cfg.get("backend", "none") != "wandb":
        return
    import wandb
    from omegaconf import OmegaConf

    from mammrl.training.logger import RunLogger

    logger = RunLogger(out_dir, logger_cfg, OmegaConf.to_container(cfg, resolve=True), "evaluate")
    try:
        columns = ["planner", *next(iter(ev.summary.values())).keys()]
        logger.log_table("eval/table3", columns, [[name, *row.values()] for name, row in ev.summary.items()])
        images = {f"figures/{k}": wandb.Image(str(p)) for k, p in files.items() if p.suffix == ".png"}
        logger.wandb.experiment.log(images)
    finally:
        logger.close()


@hydra.main(config_path=hydra_config_path(), config_name="evaluate", version_base="1.3")
def app(cfg: DictConfig) -> None:
    """The Hydra app: one evaluation into Hydra's run directory."""
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        run_evaluation(cfg, out_dir)
    except Exception as e:
        sys.exit(error_status(e, out_dir))


#: ``python -m mammrl.evaluate``: the app, with Hydra's errors about the command line (an
#: unknown ``scene=``) reported as bad input
main = hydra_command(app)


if __name__ == "__main__":
    sys.exit(main())
