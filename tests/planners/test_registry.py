"""The planner registry: what evaluation and the latency bench run, and adding a baseline."""

import json

import numpy as np
import pytest
from omegaconf import OmegaConf

from mammrl.paths import conf_dir
from mammrl.planners import PlanResult, path_costs
from mammrl.planners import registry as reg
from mammrl.planners.registry import REGISTRY, PlannerEntry, baseline_rows, get
from tests.evaluation.test_evaluate_ompl import evaluation, free_queries, no_figures, scene  # noqa: F401


def test_the_registry_lists_what_evaluate_and_the_latency_bench_run():
    assert {n: e.kind for n, e in REGISTRY.items()} == {
        "learned": "learned",
        "prm": "sampling",
        "reference": "reference",
        "ompl": "sampling",
    }
    cfg = OmegaConf.to_container(OmegaConf.load(conf_dir() / "evaluate.yaml"))
    sections = {name: cfg[name] for name in ("prm", "reference", "ompl")}
    assert [row for row, _, _ in baseline_rows(sections)] == ["prm", "reference"]  # ompl.planners: []
    sections["ompl"]["planners"] = ["rrt_connect", "bit_star"]
    sections["reference"]["enabled"] = False
    rows = list(baseline_rows(sections, validate_step=0.02))
    assert [row for row, _, _ in rows] == ["prm", "ompl_rrt_connect", "ompl_bit_star"]
    assert rows[1][2] == {
        "time_limit": None,
        "simplify": True,
        "seed": 0,
        "planner": "rrt_connect",
        "validate_step": 0.02,
    }
    assert "validate_step" not in rows[0][2]
    # the latency bench's rows: every baseline at its defaults, OMPL's named with a space
    latency = {"ompl": {"planners": ["rrt_connect"]}}
    assert [(row, e.batched) for row, e, _ in baseline_rows(latency, sep=" ")] == [
        ("prm", True),
        ("reference", True),
        ("ompl rrt_connect", False),
    ]


def test_an_unknown_planner_is_an_error_naming_the_known_ones():
    known = r"\['learned', 'prm', 'reference', 'ompl'\]"
    with pytest.raises(ValueError, match=rf"unknown planner 'rrt'; known planners: {known}"):
        get("rrt")
    with pytest.raises(ValueError, match=r"unknown planner 'prn'"):
        list(baseline_rows({"prn": {}}))
    with pytest.raises(ValueError, match=r"kind 'classical' is unknown; expected one of"):
        PlannerEntry("x", "classical", _straight)


class _Straight:
    """The straight segment of every query: a baseline for the test."""

    def __init__(self, workcell, marker):
        self.scene, self.marker = workcell, marker

    def plan(self, start, goal, obstacles=None, allow_outside=False):
        paths = [
            np.stack([s, g]) for s, g in zip(np.asarray(start, float), np.asarray(goal, float), strict=True)
        ]
        return PlanResult(
            np.ones(len(paths), bool), paths, path_costs(paths), 0.0, [self.marker] * len(paths)
        )


def _straight(workcell, section, name="straight"):
    return _Straight(workcell, str(section.get("marker", "")))


def test_a_new_baseline_is_one_registry_entry(tmp_path, monkeypatch, free_queries):  # noqa: F811
    monkeypatch.setitem(reg.REGISTRY, "straight", PlannerEntry("straight", "sampling", _straight))
    ev, files = evaluation(tmp_path, "eval", free_queries, "+straight.marker=m")
    assert list(ev.records) == ["prm", "straight"]
    rows = json.loads(files["straight"].read_text())["queries"]
    assert [r["success"] for r in rows] == [True, True] and [r["reason"] for r in rows] == ["m", "m"]
    ev, _ = evaluation(tmp_path, "off", free_queries, "+straight.enabled=false")
    assert list(ev.records) == ["prm"]
