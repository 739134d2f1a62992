"""The evaluation: validation before metrics, Table 3 numbers, the written files."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from mammrl.envs import QuerySet
from mammrl.evaluation.core import evaluate_planners
from mammrl.planners import PlanResult, path_cost
from mammrl.scene import load_scene

HOME = [0.0, -math.pi / 2, math.pi / 2]


class Scripted:
    """Returns a fixed path per query: straight, with a detour waypoint, or a bad one."""

    def __init__(self, kind, detour=None):
        self.kind, self.detour = kind, detour

    def plan(self, start, goal):
        s, g = np.asarray(start, float)[0], np.asarray(goal, float)[0]
        if self.kind == "straight":
            path = np.stack([s, g])
        elif self.kind == "detour":
            path = np.stack([s, (s + g) / 2 + self.detour, g])
        elif self.kind == "through_bar":  # valid ends, the middle waypoint in the bar
            bar = np.array([math.atan2(0.18, 0.25)] + HOME[1:] + HOME)
            path = np.stack([s, bar, g])
        else:  # misses the goal by a little
            path = np.stack([s, g + 1e-3])
        return PlanResult(np.array([True]), [path], np.array([path_cost(path)]), 0.0, [""])


@pytest.fixture(scope="module")
def setup():
    scene = load_scene("dual_arm")
    starts = [[-1.0] + HOME[1:] + HOME, [-0.5] + HOME[1:] + [0.5] + HOME[1:]]
    goals = [[-0.6] + HOME[1:] + HOME, [-1.0, -1.3, 1.3] + [0.8] + HOME[1:]]
    qs = QuerySet(torch.tensor(starts), torch.tensor(goals))
    assert scene.segment_valid(qs.start, qs.goal, 0.01).all()
    return scene, qs


def test_metrics_against_hand_values(setup):
    scene, qs = setup
    up = np.array([0, 0, 0, 0, 0, 0.1])  # q6 is the same at both ends of both queries
    planners = {"prm": Scripted("detour", up), "reference": Scripted("straight"), "sac": Scripted("straight")}
    ev = evaluate_planners(planners, scene, qs, 0.01)
    assert torch.equal(qs.start[:, 5], qs.goal[:, 5])
    straight = np.linalg.norm((qs.goal - qs.start).double().numpy(), axis=1)
    half = straight / 2
    detour = 2 * np.sqrt(half**2 + 0.1**2)  # two legs, each the hypotenuse of half and 0.1
    summary = ev.summary
    assert summary["sac"]["success"] == 1.0 and summary["sac"]["common_queries"] == 2
    assert summary["sac"]["path_cost"] == pytest.approx(straight.mean())
    assert summary["prm"]["path_cost"] == pytest.approx(detour.mean())
    assert summary["sac"]["cost_percent_of_prm"] == pytest.approx(100 * straight.mean() / detour.mean())
    assert summary["prm"]["gap_to_reference_percent"] == pytest.approx(100 * np.mean(detour / straight - 1))
    assert summary["sac"]["gap_to_reference_percent"] == pytest.approx(0.0)
    assert summary["sac"]["roughness"] == pytest.approx(0.0, abs=1e-9)
    # the detour's one corner is resample point 50 of 101, its second difference there
    # 100 L (u2 - u1) with |u2 - u1|^2 = 0.04 / (L/2)^2: 1600, averaged over 99 points
    assert summary["prm"]["roughness"] == pytest.approx(1600 / 99, rel=1e-6)
    # execution time of a straight move: a triangle in its largest joint move D (every joint
    # 4.817 rad/s, 5 rad/s²; D < v²/a), 2 sqrt(D / a); TOPP-RA on its grid within 5%
    moves = np.abs((qs.goal - qs.start).double().numpy()).max(axis=1)
    assert (moves < 4.817**2 / 5).all()
    assert summary["sac"]["execution_s"] == pytest.approx(np.mean(2 * np.sqrt(moves / 5)), rel=0.05)
    assert summary["prm"]["execution_s"] > summary["sac"]["execution_s"]  # longer, with a corner


class FailsOn:
    """A scripted planner that fails the queries starting at ``starts``."""

    def __init__(self, inner, starts):
        self.inner, self.starts = inner, np.asarray(starts, float)

    def plan(self, start, goal):
        if any(np.array_equal(np.asarray(start, float)[0], s) for s in self.starts):
            return PlanResult(np.array([False]), [None], np.array([np.inf]), 0.0, ["scripted failure"])
        return self.inner.plan(start, goal)


def test_table3_averages_over_the_queries_every_planner_solved(setup):
    """sac fails query 1: every planner's costs and ratios are over query 0 alone, while
    success still counts both queries."""
    scene, qs = setup
    up = np.array([0, 0, 0, 0, 0, 0.1])
    planners = {
        "prm": Scripted("detour", up),
        "reference": Scripted("straight"),
        "sac": FailsOn(Scripted("straight"), qs.start[1:].double().numpy()),
    }
    summary = evaluate_planners(planners, scene, qs, 0.01).summary
    straight = float(np.linalg.norm((qs.goal[0] - qs.start[0]).double().numpy()))
    detour = 2 * np.sqrt((straight / 2) ** 2 + 0.1**2)
    assert [summary[n]["common_queries"] for n in planners] == [1, 1, 1]
    assert [summary[n]["success"] for n in planners] == [1.0, 1.0, 0.5]
    assert summary["sac"]["path_cost"] == pytest.approx(straight)
    assert summary["prm"]["path_cost"] == pytest.approx(detour)
    assert summary["sac"]["cost_percent_of_prm"] == pytest.approx(100 * straight / detour)
    assert summary["prm"]["gap_to_reference_percent"] == pytest.approx(100 * (detour / straight - 1))
    move = float(np.abs((qs.goal[0] - qs.start[0]).double().numpy()).max())  # query 0 alone
    assert summary["sac"]["execution_s"] == pytest.approx(2 * np.sqrt(move / 5), rel=0.05)


def test_batched_evaluation_gives_the_same_paths(setup):
    scene, qs = setup
    up = np.array([0, 0, 0, 0, 0, 0.1])
    one = evaluate_planners({"prm": Scripted("detour", up), "sac": Scripted("straight")}, scene, qs)
    assert one.summary["sac"]["success"] == 1.0
    batch = evaluate_planners({"sac": BatchStraight()}, scene, qs, batched=True)
    np.testing.assert_allclose(batch.records["sac"].cost, one.records["sac"].cost)
    for a, b in zip(batch.records["sac"].paths, one.records["sac"].paths, strict=True):
        np.testing.assert_array_equal(a, b)


def test_planning_time_per_query(setup, monkeypatch):
    """One at a time: each query its own call's time; batched: the call's time over B."""
    import mammrl.evaluation.core as core

    scene, qs = setup
    clock = {"t": 0.0}
    monkeypatch.setattr(core, "time", SimpleNamespace(perf_counter=lambda: clock["t"]))

    class Slow:
        def __init__(self, inner, seconds):
            self.inner, self.seconds = inner, seconds

        def plan(self, start, goal):
            clock["t"] += self.seconds
            return self.inner.plan(start, goal)

    single = evaluate_planners({"sac": Slow(Scripted("straight"), 0.1)}, scene, qs)
    np.testing.assert_allclose(single.records["sac"].time_s, [0.1, 0.1])
    batch = evaluate_planners({"sac": Slow(BatchStraight(), 0.3)}, scene, qs, batched=True)
    np.testing.assert_allclose(batch.records["sac"].time_s, [0.15, 0.15])
    assert batch.summary["sac"]["time_ms_median"] == pytest.approx(150.0)


class BatchStraight:
    def plan(self, start, goal):
        paths = [np.stack([s, g]) for s, g in zip(np.asarray(start), np.asarray(goal), strict=True)]
        return PlanResult(
            np.ones(len(paths), bool), paths, np.array([path_cost(p) for p in paths]), 0.0, [""] * len(paths)
        )


def test_invalid_paths_are_failures_before_any_metric(setup):
    scene, qs = setup
    ev = evaluate_planners(
        {"bad": Scripted("through_bar"), "off": Scripted("off"), "ok": Scripted("straight")}, scene, qs
    )
    bad, off = ev.records["bad"], ev.records["off"]
    assert not bad.success.any() and all(p is None for p in bad.paths)
    assert all("failed validation" in r for r in bad.reason)
    assert not off.success.any() and all("exactly" in r for r in off.reason)
    assert np.isinf(bad.cost).all() and ev.common.sum() == 0
    assert ev.summary["ok"]["success"] == 1.0


def test_files_are_written(setup, tmp_path):
    scene, qs = setup
    ev = evaluate_planners(
        {"prm": Scripted("detour", np.array([0, 0, 0, 0, 0, 0.1])), "sac": Scripted("straight")}, scene, qs
    )
    files = ev.write(tmp_path)
    md = files["markdown"].read_text()
    assert "| sac | 1.000 |" in md and "3.0862" in md and "| prm |" in md  # ours beside the paper's
    rows = files["csv"].read_text().splitlines()
    assert rows[0].startswith("planner,success,path_cost") and len(rows) == 3
    data = json.loads(files["sac"].read_text())
    assert data["planner"] == "sac" and len(data["queries"]) == 2
    q0 = data["queries"][0]
    assert q0["success"] and q0["path"][0] == q0["start"] and q0["path"][-1] == q0["goal"]


def test_the_papers_figures_only_beside_its_scene(setup, tmp_path):
    """Off the paper's scene (paper=False) neither table3.md nor table3.csv carries the
    paper's Table 3 figures; ours are the same."""
    import csv

    scene, qs = setup
    planners = {"prm": Scripted("detour", np.array([0, 0, 0, 0, 0, 0.1])), "sac": Scripted("straight")}
    ev = evaluate_planners(planners, scene, qs)
    ours, other = ev.write(tmp_path / "paper"), ev.write(tmp_path / "other", paper=False)
    with_paper, without = ours["markdown"].read_text(), other["markdown"].read_text()
    assert "paper: cost" in with_paper and "3.0862" in with_paper and "3.4162" in with_paper
    assert "paper:" not in without and "3.0862" not in without and "3.4162" not in without
    assert "not on the paper's scene" in without
    row = next(line for line in without.splitlines() if line.startswith("| sac |"))
    assert row.count("|") == 9 and row in with_paper.replace(" 3.0862 | 90.3 | 0.0206 |", "")
    with open(other["csv"]) as f:
        rows = {r["planner"]: r for r in csv.DictReader(f)}
    assert rows["sac"]["paper_path_cost"] == rows["prm"]["paper_cost_percent"] == ""
    assert float(rows["sac"]["path_cost"]) == pytest.approx(ev.summary["sac"]["path_cost"])


def test_evaluate_command_writes_table_and_figures(tmp_path, tiny_run):
    """The session's tiny run (read only: the evaluations write under tmp_path)."""
    from mammrl.evaluate import run_evaluation
    from mammrl.paths import conf_dir

    run = tiny_run
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                f"runs.sac={run}",
                "queries.num=5",
                "prm.n_samples=600",
                "reference.n_samples=600",
                f"cache_dir={tmp_path / 'cache'}",
            ],
        )
    ev, files = run_evaluation(cfg, tmp_path / "eval")
    assert set(ev.records) == {"sac", "prm", "reference"}
    runs = list((tmp_path / "eval" / "wandb").glob("offline-run-*/run-*.wandb"))
    assert (
        len(runs) == 1 and b"eval/table3" in runs[0].read_bytes() and b"figures/fig12" in runs[0].read_bytes()
    )
    for name in (
        "markdown",
        "csv",
        "sac",
        "prm",
        "reference",
        "fig11",
        "fig12_costs",
        "fig13_cost_difference",
        "fig6_7",
        "fig8",
    ):
        assert files[name].is_file() and files[name].stat().st_size > 0
    assert files["fig12_costs"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the evaluation's procedure has the fallback on (issue 25): how often it answered is
    # under the table and in the learned row's JSON; no other row records it
    sac = ev.records["sac"]
    answered = sum(
        bool(ok) and who == "rrt_connect" for who, ok in zip(sac.answered_by, sac.success, strict=True)
    )
    text = files["markdown"].read_text()
    assert "fallback=rrt_connect, fallback_time_limit=1.0" in text
    assert f"Queries answered by the fallback (no learned rollout valid; OMPL): sac {answered} of 5" in text
    assert json.loads(files["sac"].read_text())["fallback_answered"] == answered
    assert ev.records["prm"].answered_by is None
    # the command line wins over conf/evaluate.yaml, whose values win over the run's; null
    # keeps the run's own (its config.yaml: trained with the defaults)
    own = OmegaConf.load(run / "config.yaml").eval
    for overrides, expected in [
        (
            ["attempts=3", "shortcut=true"],
            "attempts=3, lazy_attempts=True, give_up=10, sample_give_up=0, shortcut=False, "
            "final_approach=True, exact_moves=True",
        ),
        (
            ["attempts=null", "final_approach=false", "exact_moves=null", "fallback=false"],
            f"attempts={own.attempts}, lazy_attempts=True, give_up=10, sample_give_up=0, shortcut=False, "
            "final_approach=False, "
            f"exact_moves={own.exact_moves}",
        ),
    ]:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            again = compose(
                "evaluate",
                overrides=[f"runs.sac={run}", "queries.num=2", "prm.enabled=false", "reference.enabled=false"]
                + [f"cache_dir={tmp_path / 'cache'}", "logger.backend=none", *overrides],
            )
        listed, out = run_evaluation(again, tmp_path / f"eval-{overrides[0]}")
        assert f"- sac: {expected}, sampling=stuck" in out["markdown"].read_text()
        off = "fallback=false" in overrides
        assert ("fallback=None" in out["markdown"].read_text()) == off
        assert ("Queries answered by the fallback" in out["markdown"].read_text()) != off
        if "shortcut=true" in overrides:  # the same planner beside it, its chosen paths shortcut
            short = expected.replace("shortcut=False", "shortcut=True")
            assert f"- sac+shortcut: {short}, sampling=stuck" in out["markdown"].read_text()
            raw, cut = listed.records["sac"], listed.records["sac+shortcut"]
            assert (raw.success == cut.success).all() and (cut.cost <= raw.cost + 1e-9).all()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        bad = compose("evaluate", overrides=[f"queries.file={tmp_path / 'missing.npz'}", "prm.enabled=false"])
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        run_evaluation(bad, tmp_path / "eval2")


def test_transfer_plans_a_two_arm_run_on_three_arms(tmp_path):
    """A dual_arm run with the arm network is refused on triple_arm unless transfer=true;
    then it plans 9-D paths there, validated like every other planner's."""
    from mammrl.evaluate import run_evaluation
    from mammrl.paths import conf_dir
    from mammrl.training.loop import train
    from tests.training.test_train import config

    run = tmp_path / "two"
    arms = ["network.arch=arms", "network.arm_embed=16", "network.attention_heads=2"]
    train(config(*arms, "train.max_frames=128", "eval.every_frames=1000000"), run)
    from mammrl.envs import make_query_set

    triple = load_scene("triple_arm")
    qs = make_query_set(triple, 4, seed=0, min_distance=0.05)
    near = qs.start[:2] + 0.05 * torch.nn.functional.normalize(qs.goal[:2] - qs.start[:2], dim=-1)
    assert triple.segment_valid(qs.start[:2], near, 0.01).all()  # visible, within one action
    np.savez(tmp_path / "q.npz", start=qs.start.numpy(), goal=torch.cat([near, qs.goal[2:]]).numpy())
    common = [
        f"runs.sac={run}",
        "scene=triple_arm",
        f"queries.file={tmp_path / 'q.npz'}",
        "prm.enabled=false",
    ]
    common += ["reference.enabled=false", "logger.backend=none", "attempts=1"]
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        refused, allowed = (
            compose("evaluate", overrides=[*common, f"transfer={t}"]) for t in ("false", "true")
        )
    with pytest.raises(ValueError, match="trained on scene 'dual_arm', not 'triple_arm' .*transfer=true"):
        run_evaluation(refused, tmp_path / "refused")
    ev, _ = run_evaluation(allowed, tmp_path / "allowed")
    record = ev.records["sac"]
    assert record.success[:2].all()  # the final approach solves them, whatever the weights
    assert all(record.paths[i].shape == (2, 9) for i in (0, 1))


def test_a_path_whose_timed_motion_collides_has_no_execution_time(setup, monkeypatch):
    """retime refuses a validated path whose executed motion touches an obstacle between
    the validation's check points: the path still counts as solved, it is counted as
    untimed, and every planner's execution time is averaged over the other queries."""
    import mammrl.evaluation.core as core
    from mammrl.evaluation.core import table3_markdown
    from mammrl.trajectory import TrajectoryError, retime

    scene, qs = setup
    first = qs.start[0].double().numpy()

    def refuse_sac_on_query_0(scene_, path, **kw):
        if len(path) == 2 and np.array_equal(path[0], first):  # sac's straight path, not prm's detour
            raise TrajectoryError("the path is not collision-free")
        return retime(scene_, path, **kw)

    monkeypatch.setattr(core, "retime", refuse_sac_on_query_0)
    up = np.array([0, 0, 0, 0, 0, 0.1])
    planners = {"sac": Scripted("straight"), "prm": Scripted("detour", up)}
    ev = evaluate_planners(planners, scene, qs, 0.01, reference=None, baseline=None)
    sac, prm = ev.summary["sac"], ev.summary["prm"]
    assert sac["success"] == 1.0 and sac["untimed"] == 1 and prm["untimed"] == 0
    move = float(np.abs((qs.goal[1] - qs.start[1]).double().numpy()).max())
    assert sac["execution_s"] == pytest.approx(2 * np.sqrt(move / 5), rel=0.05)  # query 1 alone
    assert prm["execution_s"] == pytest.approx(retime(scene, ev.records["prm"].paths[1]).duration)
    text = table3_markdown(ev.summary, 2)
    assert "between the validation's check points (no execution time; mammrl.trajectory): sac 1" in text
    assert sac["timed_queries"] == 1 and "execution time: the 1 of them whose paths all have one" in text


class StraightEach:
    """Returns the straight segment for every query (one call for all, layouts accepted)."""

    def plan(self, start, goal, obstacles=None):
        paths = [
            np.stack([s, g]) for s, g in zip(np.asarray(start, float), np.asarray(goal, float), strict=True)
        ]
        return PlanResult(np.ones(len(paths), bool), paths, np.array([path_cost(p) for p in paths]), 0.0)


def test_a_layout_sweep_validates_each_path_in_its_own_layout():
    from mammrl.envs import EnvConfig, make_query_set

    scene = load_scene("dual_arm_layouts")
    qs = make_query_set(scene, 30, seed=2, min_distance=EnvConfig.from_file().goal_tolerance, per_layout=5)
    ev = evaluate_planners({"straight": StraightEach()}, scene, qs, 0.01, reference=None, baseline=None)
    own = [
        bool(scene.with_obstacles(qs.obstacles[i]).segment_valid(qs.start[i], qs.goal[i], 0.01))
        for i in range(30)
    ]
    assert ev.records["straight"].success.tolist() == own and 0 < np.mean(own) < 1
    assert all(
        r == "returned path failed validation"
        for r, ok in zip(ev.records["straight"].reason, own, strict=True)
        if not ok
    )


def test_one_at_a_time_in_layouts_times_each_query_alone_in_its_own_layout(monkeypatch):
    """Queries with layouts, not batched: one call per query with its own layout, each timed
    by its own call (a planner's p95 is then its own, not the batch's mean); batched: one call."""
    import mammrl.evaluation.core as core
    from mammrl.envs import EnvConfig, make_query_set

    scene = load_scene("dual_arm_layouts")
    qs = make_query_set(scene, 6, seed=2, min_distance=EnvConfig.from_file().goal_tolerance, per_layout=3)
    clock, calls = {"t": 0.0}, []
    monkeypatch.setattr(core, "time", SimpleNamespace(perf_counter=lambda: clock["t"]))

    class Recording(StraightEach):
        def plan(self, start, goal, obstacles=None):
            calls.append((np.array(start), torch.as_tensor(obstacles).numpy().copy()))
            clock["t"] += 0.01 * len(calls)  # the k-th call takes k hundredths of a second
            return super().plan(start, goal, obstacles)

    ev = evaluate_planners({"one": Recording()}, scene, qs, 0.01, reference=None, baseline=None)
    assert len(calls) == 6
    for i, (start, lay) in enumerate(calls):
        np.testing.assert_array_equal(start, qs.start[i : i + 1].double().numpy())
        np.testing.assert_array_equal(lay, qs.obstacles[i : i + 1].numpy())
    np.testing.assert_allclose(ev.records["one"].time_s, 0.01 * np.arange(1, 7))
    calls.clear()
    evaluate_planners({"all": Recording()}, scene, qs, 0.01, reference=None, baseline=None, batched=True)
    assert len(calls) == 1 and calls[0][0].shape == (6, scene.dof)


def test_evaluate_command_sweeps_layouts(tmp_path):
    """A layout policy, a fixed-layout policy of the same arms (planning blind in each layout,
    also timed on its own scene), and PRM and the reference rebuilt per layout."""
    from mammrl.evaluate import run_evaluation
    from mammrl.paths import conf_dir
    from mammrl.training.loop import train
    from tests.planners.test_layouts import train_tiny_layout_run
    from tests.training.test_train import config

    layouts, fixed = train_tiny_layout_run(tmp_path / "layouts"), tmp_path / "fixed"
    train(config("train.max_frames=128", "eval.every_frames=1000000"), fixed)
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                "scene=dual_arm_layouts",
                f"runs.sac={layouts}",
                f"+runs.fixed={fixed}",
                "queries.num=6",
                "queries.per_layout=3",
                "prm.n_samples=300",
                "reference.n_samples=300",
                "attempts=1",
                "logger.backend=none",
                f"cache_dir={tmp_path / 'cache'}",
            ],
        )
    ev, files = run_evaluation(cfg, tmp_path / "eval")
    assert set(ev.records) == {"sac", "fixed", "prm", "reference"}
    table3 = files["markdown"].read_text()  # not the paper's scene: no paper's figures beside
    assert "paper:" not in table3 and "3.0862" not in table3 and "| sac | " in table3
    assert ev.queries.obstacles.shape == (6, 2, 9)
    table = files["layouts_md"].read_text()
    assert table.startswith("Layout sweep: 6 queries over 2 layouts (3 each)")
    assert "| fixed on its own scene (dual_arm) |" in table and "| reference |" in table
    assert files["fig_layouts"].is_file()
    rows = json.loads(files["prm"].read_text())["queries"]
    assert rows[0]["obstacles"] == ev.queries.obstacles[0].tolist()
    assert len({json.dumps(r["obstacles"]) for r in rows}) == 2
    # PRM's time per query: its layout's build shared by the layout's 3 queries
    prm = ev.records["prm"].time_s
    assert prm[0] == prm[1] == prm[2] and prm[3] == prm[4] == prm[5] and prm.min() > 0


def test_planners_take_each_query_in_turn_so_a_slower_machine_falls_on_all():
    """evaluate_planners plans query i with every planner before query i + 1: the calls
    alternate, and each planner's paths, reasons and answerers are its own, in query order."""
    calls = []

    class Echo:
        def __init__(self, name):
            self.name = name

        def plan(self, start, goal):
            calls.append((self.name, float(start[0, 0])))
            path = np.stack([start[0], goal[0]]) if self.name == "a" else None
            return PlanResult(
                success=np.array([path is not None]),
                paths=[path],
                cost=np.array([0.0 if path is not None else np.inf]),
                time_s=0.0,
                reason=["" if path is not None else f"{self.name} gave up"],
                planner=["learned" if path is not None else ""],
            )

    from mammrl.evaluation.core import plan_in_turn

    start = np.arange(3, dtype=float)[:, None] * np.ones((3, 2))
    goal = start + 0.5
    who = {"a": [], "b": []}
    got = plan_in_turn({"a": Echo("a"), "b": Echo("b")}, start, goal, who)
    assert calls == [(n, float(i)) for i in range(3) for n in ("a", "b")]
    (a_paths, a_reason, a_times), (b_paths, b_reason, _) = got["a"], got["b"]
    assert [p[0, 0] for p in a_paths] == [0.0, 1.0, 2.0] and np.array_equal(a_paths[2][1], goal[2])
    assert b_paths == [None] * 3 and b_reason == ["b gave up"] * 3 and a_reason == [""] * 3
    assert who == {"a": ["learned"] * 3, "b": [""] * 3} and len(a_times) == 3 and min(a_times) >= 0
