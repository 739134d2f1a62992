"""``python -m mammrl.evaluate ompl.planners=[...]``: OMPL's planners as rows of Table 3, run in
process as the other evaluation tests run it (Hydra's compose, then ``run_evaluation``)."""

import csv
import json
import math

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from mammrl.evaluate import run_evaluation
from mammrl.paths import conf_dir
from mammrl.planners import validate_paths
from mammrl.scene import load_scene
from tests.planners.test_prm import GOAL, START  # a query whose straight segment crosses the bar

HOME = [0.0, -math.pi / 2, math.pi / 2]
FREE_STARTS = [[-1.0] + HOME[1:] + HOME, [-0.5] + HOME[1:] + [0.5] + HOME[1:]]
FREE_GOALS = [[-0.6] + HOME[1:] + HOME, [-1.0, -1.3, 1.3] + [0.8] + HOME[1:]]


def evaluation(tmp_path, name, queries, *overrides):
    """run_evaluation of conf/evaluate.yaml with no learned run, on the query file ``queries``."""
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                f"queries.file={queries}",
                "reference.enabled=false",
                "logger.backend=none",
                f"cache_dir={tmp_path / 'cache'}",
                *overrides,
            ],
        )
    return run_evaluation(cfg, tmp_path / name)


@pytest.fixture(autouse=True)
def no_figures(monkeypatch):
    """The figures are tested with the evaluate command's other tests: here they would only
    take most of the time."""
    import mammrl.evaluation.figures as figures

    monkeypatch.setattr(figures, "path_figure", lambda *args, **kwargs: args[2])
    monkeypatch.setattr(figures, "cost_figures", lambda *args, **kwargs: [])


@pytest.fixture(scope="module")
def scene():
    return load_scene("dual_arm")


@pytest.fixture
def free_queries(tmp_path, scene):
    """Two queries whose straight segments are free: any planner solves them at once."""
    path = tmp_path / "free.npz"
    start, goal = np.array(FREE_STARTS), np.array(FREE_GOALS)
    assert validate_paths(scene, [np.stack(q) for q in zip(start, goal, strict=True)], 0.01).all()
    np.savez(path, start=start, goal=goal)
    return path


def test_ompl_planners_are_rows_of_the_table_and_their_json(tmp_path, scene, free_queries):
    """Each planner of ompl.planners is a row ompl_<planner>: its JSON holds validated paths
    joining each query's ends exactly, and its table row is computed from them (success,
    cost over the queries every planner solved, cost as a percentage of PRM's)."""
    ev, files = evaluation(
        tmp_path,
        "eval",
        free_queries,
        "ompl.planners=[rrt_connect,prm_star]",
        "ompl.time_limit=0.3",
        "prm.n_samples=300",
    )
    names = ["prm", "ompl_rrt_connect", "ompl_prm_star"]
    assert list(ev.records) == names
    rows = {n: json.loads((tmp_path / "eval" / f"planner_{n}.json").read_text())["queries"] for n in names}
    for name in names[1:]:
        assert json.loads(files[name].read_text())["planner"] == name
        queries = rows[name]
        assert len(queries) == 2
        for q, s, g in zip(queries, FREE_STARTS, FREE_GOALS, strict=True):
            assert q["success"], q["reason"]  # a free straight segment: found at once
            path = np.array(q["path"])
            assert path[0].tolist() == q["start"] and path[-1].tolist() == q["goal"]  # exactly
            np.testing.assert_allclose([q["start"], q["goal"]], [s, g], atol=1e-6)  # the file's
            assert validate_paths(scene, [path], 0.01)[0]
            assert q["cost"] == pytest.approx(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    solved = np.array([[q["success"] for q in rows[n]] for n in names])
    common = solved.all(0)
    assert common.any()
    cost = {n: np.array([q["cost"] if q["success"] else np.nan for q in rows[n]]) for n in names}
    with open(files["csv"], newline="") as f:
        table = {row["planner"]: row for row in csv.DictReader(f)}
    assert list(table) == names
    for i, name in enumerate(names):
        row = table[name]
        assert float(row["success"]) == pytest.approx(solved[i].mean())
        assert float(row["path_cost"]) == pytest.approx(cost[name][common].mean())
        expected = 100 * cost[name][common].mean() / cost["prm"][common].mean()
        assert float(row["cost_percent_of_prm"]) == pytest.approx(expected)
        assert int(row["common_queries"]) == common.sum()
    markdown = files["markdown"].read_text()
    for name in names[1:]:
        assert f"| {name} | {solved[names.index(name)].mean():.3f} |" in markdown


def test_the_ompl_section_reaches_each_planner(tmp_path, scene):
    """ompl.time_limit goes to the named planner: a microsecond is too short for PRM* to
    join a query around the bar, and its row says so with prm_star's own reason."""
    path = tmp_path / "bar.npz"
    np.savez(path, start=np.array([START]), goal=np.array([GOAL]))
    ev, files = evaluation(
        tmp_path, "eval", path, "ompl.planners=[prm_star]", "ompl.time_limit=1e-6", "prm.enabled=false"
    )
    assert list(ev.records) == ["ompl_prm_star"]
    (q,) = json.loads(files["ompl_prm_star"].read_text())["queries"]
    assert not q["success"] and q["path"] is None
    assert q["reason"] == "prm_star: no exact solution in 1e-06 s"
    with pytest.raises(ValueError, match=r"ompl\.planner='rrt' is unknown"):
        evaluation(tmp_path, "bad", path, "ompl.planners=[rrt]", "prm.enabled=false")


def test_evaluate_on_the_workcell_family_plans_held_out_cells_each_in_its_own(tmp_path):
    """scene=workcells: queries in held-out cells of the family; the family's weights plan on
    the template, PRM and RRT-Connect are built per cell; cells.md gives each planner's
    success per arm count, which the evaluation's own records give again."""
    import torch

    from mammrl.agents.checkpoint import build_algorithm, save_checkpoint
    from mammrl.scene import load_scene_config
    from tests.training.test_train import config

    cfg = config("scene=workcells", "network.arm_embed=16", "network.attention_heads=2")
    from omegaconf import OmegaConf

    plain = OmegaConf.to_container(cfg, resolve=True)
    torch.manual_seed(0)
    run = tmp_path / "family.pt"
    save_checkpoint(run, plain, build_algorithm(plain, "cpu")[0].state_dict(), {}, {})
    assert "cell" in load_scene_config("workcells")
    overrides = ["scene=workcells", f"runs.sac={run}", "queries.num=6", "queries.per_layout=2"]
    overrides += ["prm.n_samples=300", "ompl.planners=[rrt_connect]", "fallback=false", "attempts=2"]
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        ecfg = compose(
            "evaluate",
            overrides=[
                *overrides,
                "reference.enabled=false",
                "logger.backend=none",
                f"cache_dir={tmp_path / 'c'}",
            ],
        )
    ev, files = run_evaluation(ecfg, tmp_path / "out")
    assert {"sac", "prm", "ompl_rrt_connect"} <= set(ev.records)
    assert ev.records["ompl_rrt_connect"].success.mean() > 0.5
    with open(files["cells_csv"]) as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        rec = ev.records[r["planner"]]
        if r["arms"] == "all":
            assert float(r["success"]) == pytest.approx(rec.success.mean())
    counts = {r["arms"] for r in rows} - {"all"}
    assert counts and all(2 <= int(c) <= 6 for c in counts)
