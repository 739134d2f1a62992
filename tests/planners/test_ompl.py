"""OMPL's planners as baselines: valid paths under the scene's rules, failures with a reason."""

import builtins

import numpy as np
import pytest
import torch

from mammrl.planners import make_ompl, validate_paths
from mammrl.planners.ompl import OMPLPlanner
from tests.planners.test_prm import GOAL, START  # a query whose straight segment crosses the bar


@pytest.mark.parametrize("planner", ["rrt_connect", "bit_star"])
def test_ompl_plans_around_the_bar(dual_arm, planner):
    assert not dual_arm.segment_valid(torch.tensor(START), torch.tensor(GOAL), 0.01)
    result = make_ompl(dual_arm, {"planner": planner, "time_limit": 2.0}).plan(START, GOAL)
    assert result.success.tolist() == [True] and result.reason == [""]
    path = result.paths[0]
    assert np.array_equal(path[0], START) and np.array_equal(path[-1], GOAL)
    assert validate_paths(dual_arm, [path], 0.01).tolist() == [True]
    assert result.cost[0] == pytest.approx(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def test_a_timeout_is_a_failure_with_its_reason(dual_arm):
    result = OMPLPlanner(dual_arm, planner="prm_star", time_limit=1e-6).plan(START, GOAL)
    assert result.success.tolist() == [False] and result.paths == [None]
    assert result.reason == ["prm_star: no exact solution in 1e-06 s"]


def test_ompl_bad_input(dual_arm, monkeypatch):
    with pytest.raises(ValueError, match=r"ompl.planner='rrt' is unknown; expected one of \['rrt_connect'"):
        make_ompl(dual_arm, {"planner": "rrt"})
    with pytest.raises(ValueError, match=r"ompl.time_limit=-1 is invalid"):
        make_ompl(dual_arm, {"time_limit": -1})
    with pytest.raises(ValueError, match=r"ompl.range is unknown"):
        make_ompl(dual_arm, {"range": 0.5})
    with pytest.raises(ValueError, match="in collision"):
        make_ompl(dual_arm).plan([0.6435, -1.5708, 1.5708, 0.0, -1.5708, 1.5708], GOAL)
    real = builtins.__import__

    def no_ompl(name, *args, **kwargs):
        if name == "ompl":
            raise ImportError("No module named 'ompl'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ompl)
    with pytest.raises(ImportError, match="the OMPL baselines need the 'ompl' package"):
        OMPLPlanner(dual_arm)
