"""The learned planner's fallback: a query no learned rollout solves goes to OMPL's RRT-Connect
(``PolicyPlanner(fallback=...)``), and the result records who answered each query."""

import json

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule
from torch import nn

from mammrl.envs import EnvConfig, make_query_set
from mammrl.planners import PAPER_PROCEDURE, PolicyPlanner
from mammrl.problem.procedure import PAPER, Procedure, configured, given_options
from mammrl.scene import load_scene
from tests.planners.test_policy import StraightLine

pytest.importorskip("ompl")


class Zero(nn.Module):
    """Never moves: no rollout ever reaches its goal."""

    def forward(self, q, goal):
        return torch.zeros_like(q)


def make(scene, module=None, **options):
    cfg = EnvConfig.from_file(noise_std=0.0)
    module = Zero() if module is None else module
    actor = TensorDictModule(module, in_keys=["observation", "desired_goal"], out_keys=["action"])
    return PolicyPlanner(actor, scene, cfg, **options)


@pytest.fixture(scope="module")
def scene():
    return load_scene("dual_arm")


@pytest.fixture(scope="module")
def queries(scene):
    return make_query_set(scene, 6, seed=0, min_distance=0.0763)


def dense_valid(scene, path) -> bool:
    """The independent check: every segment of the path at 0.01 rad."""
    a, b = torch.as_tensor(path[:-1]), torch.as_tensor(path[1:])
    return bool(scene.segment_valid(a, b, 0.01).all()) and bool(scene.is_valid(torch.as_tensor(path)).all())


def test_the_fallback_answers_every_query_a_stuck_policy_cannot(scene, queries):
    off = make(scene).plan(queries.start, queries.goal)
    assert not off.success.any()  # as before: the policy never moves
    assert all("not reached" in r for r in off.reason) and off.planner == [""] * 6
    res = make(scene, fallback="rrt_connect").plan(queries.start, queries.goal)
    assert res.success.all(), res.reason
    assert res.planner == ["rrt_connect"] * 6 and res.reason == [""] * 6
    for i, path in enumerate(res.paths):
        assert dense_valid(scene, path)
        np.testing.assert_array_equal(path[0], queries.start[i].double().numpy())
        np.testing.assert_array_equal(path[-1], queries.goal[i].double().numpy())
    assert np.isfinite(res.cost).all()


def test_learned_answers_stay_bit_for_bit(scene):
    qs = make_query_set(scene, 16, seed=1, min_distance=0.0763)
    straight = StraightLine(EnvConfig.from_file().alpha)
    alone = make(scene, straight).plan(qs.start, qs.goal)
    both = make(scene, straight, fallback="rrt_connect").plan(qs.start, qs.goal)
    assert alone.success.any() and not alone.success.all()  # some queries need the fallback
    for i in range(16):
        if alone.success[i]:
            assert both.planner[i] == "learned" and alone.planner[i] == "learned"
            np.testing.assert_array_equal(both.paths[i], alone.paths[i])
        else:
            assert both.planner[i] in ("rrt_connect", "")
            if both.success[i]:
                assert both.planner[i] == "rrt_connect" and dense_valid(scene, both.paths[i])
    assert both.success.sum() > alone.success.sum()


def test_a_fallback_that_runs_out_of_time_is_a_failure_with_its_reason(scene, queries):
    res = make(scene, fallback="rrt_connect", fallback_time_limit=1e-6).plan(queries.start, queries.goal)
    assert not res.success.any() and res.planner == [""] * 6
    assert all(p is None for p in res.paths)
    assert res.reason[0] == (
        "no learned rollout valid (goal not reached in 100 steps); rrt_connect found no path in 1e-06 s"
    )


def test_the_fallback_plans_each_query_in_its_own_layout():
    scene = load_scene("dual_arm_layouts")
    qs = make_query_set(scene, 4, seed=2, min_distance=0.0763, per_layout=2)
    res = make(scene, fallback="rrt_connect").plan(qs.start, qs.goal, obstacles=qs.obstacles)
    assert res.success.all(), res.reason
    assert res.planner == ["rrt_connect"] * 4
    for i, path in enumerate(res.paths):
        assert dense_valid(scene.with_obstacles(qs.obstacles[i].double().numpy()), path)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"fallback": "rrt"}, r"fallback must be None \(off\) or one of \['rrt_connect', .*\], got 'rrt'"),
        ({"fallback": True}, r"fallback must be None .*got True"),
        ({"fallback_time_limit": 0}, "fallback_time_limit must be a positive number of seconds, got 0"),
        ({"fallback_time_limit": float("nan")}, "fallback_time_limit must be .*, got nan"),
        ({"fallback_time_limit": "1"}, "fallback_time_limit must be .*, got '1'"),
    ],
)
def test_bad_fallback_options_are_clear_errors(scene, options, message):
    with pytest.raises(ValueError, match=message):
        make(scene, **options)
    p = make(scene)
    with pytest.raises(ValueError, match=message):
        with p.configured(**options):
            pass
    assert p.fallback is None and p.fallback_time_limit == 1.0


def test_the_papers_procedure_has_no_fallback(scene):
    assert PAPER.fallback is None and PAPER.is_paper and PAPER_PROCEDURE["fallback"] is None
    assert not Procedure(fallback="rrt_connect").is_paper
    assert configured().fallback == "rrt_connect"  # the evaluation's procedure: on
    assert configured("config.yaml", "eval").fallback is None  # training's held-out metric: off
    assert given_options({"fallback": False}) == {"fallback": None}
    assert given_options({"fallback": None}) == {}
    p = make(scene, fallback="bit_star")
    assert not p.follows_paper and p.options["fallback"] == "bit_star"
    with p.configured(**PAPER_PROCEDURE):
        assert p.fallback is None and p.follows_paper
    assert p.fallback == "bit_star" and p.variant().fallback == "bit_star"


def test_from_run_has_the_fallback_on_by_default(tiny_run):
    p = PolicyPlanner.from_run(tiny_run)
    assert p.fallback == "rrt_connect" and p.fallback_time_limit == 1.0
    assert PolicyPlanner.from_run(tiny_run, fallback=None).fallback is None
    assert PolicyPlanner.from_run(tiny_run, fallback="bit_star", fallback_time_limit=0.5).options[
        "fallback_time_limit"
    ] == pytest.approx(0.5)


def test_the_evaluation_reports_how_often_the_fallback_answered(scene, tmp_path):
    from mammrl.evaluation.core import evaluate_planners

    qs = make_query_set(scene, 4, seed=3, min_distance=0.0763)
    planners = {"stuck": make(scene, fallback="rrt_connect"), "alone": make(scene)}
    ev = evaluate_planners(planners, scene, qs, reference=None, baseline=None)
    assert ev.records["stuck"].answered_by == ["rrt_connect"] * 4
    assert ev.records["stuck"].fallback_answered == 4
    assert ev.records["alone"].answered_by is None  # no fallback: nothing to report
    files = ev.write(tmp_path, paper=False)
    text = files["markdown"].read_text()
    assert "Queries answered by the fallback (no learned rollout valid; OMPL): stuck 4 of 4 (100.0%)" in text
    assert "alone" not in text.split("Queries answered by the fallback")[1]
    data = json.loads(files["stuck"].read_text())
    assert data["fallback_answered"] == 4 and data["queries"][0]["answered_by"] == "rrt_connect"
    assert "fallback_answered" not in json.loads(files["alone"].read_text())
