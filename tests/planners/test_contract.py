"""The one planner contract: every planner class is a ``Planner`` and plans with ``obstacles=``."""

import inspect

import numpy as np
import pytest

from mammrl.envs import EnvConfig, make_query_set
from mammrl.planners import Planner
from mammrl.planners.layouts import PerLayoutPlanner
from mammrl.planners.prm import PRMPlanner
from mammrl.planners.reference import ReferencePlanner
from mammrl.scene import load_scene
from tests.planners.test_layouts import straight

SMALL = {"n_samples": 300, "seed": 0, "lazy": True}


def _ompl(scene):
    pytest.importorskip("ompl")
    from mammrl.planners.ompl import OMPLPlanner

    return OMPLPlanner(scene, planner="rrt_connect", time_limit=1.0)


MAKERS = {
    "policy": straight,
    "prm": lambda scene: PRMPlanner(scene, cache_dir=None, k=10, **SMALL),
    "reference": lambda scene: ReferencePlanner(scene, cache_dir=None, **SMALL),
    "ompl": _ompl,
}


@pytest.fixture(scope="module")
def scene():
    return load_scene("dual_arm_layouts")


@pytest.fixture(scope="module")
def query(scene):
    """Two queries in two layouts: the first joined by its straight segment, the second not."""
    qs = make_query_set(scene, 2, seed=0, min_distance=EnvConfig.from_file().goal_tolerance, per_layout=1)
    direct = scene.segment_valid(qs.start.double(), qs.goal.double(), 0.01, obstacles=qs.obstacles)
    assert direct.tolist() == [True, False]
    return qs.start, qs.goal, qs.obstacles


@pytest.mark.parametrize("name", [*MAKERS, "per_layout"])
def test_every_planner_plans_a_query_in_its_layout(scene, query, name):
    """Planned with ``obstacles=``, each query gets the answer of the planner built on its
    layout's fixed scene, and the path is valid there."""
    start, goal, lay = query
    make = MAKERS["prm" if name == "per_layout" else name]
    planner = PerLayoutPlanner(scene, make) if name == "per_layout" else make(scene)
    assert isinstance(planner, Planner)  # the method exists: its signature is checked here
    params = inspect.signature(planner.plan).parameters
    assert list(params)[:4] == ["start", "goal", "obstacles", "allow_outside"]
    assert params["obstacles"].default is None and params["allow_outside"].default is False
    res = planner.plan(start, goal, obstacles=lay)
    assert res.success[0] and (name == "policy" or res.success[1])
    for i in range(2):
        fixed = scene.with_obstacles(lay[i])
        own = make(fixed).plan(start[i : i + 1], goal[i : i + 1])
        assert bool(res.success[i]) == bool(own.success[0])
        if res.success[i]:
            path = res.paths[i]
            assert fixed.segment_valid(path[:-1], path[1:], 0.01).all()
            if name != "ompl":  # OMPL's path depends on its seed generator's draws so far
                np.testing.assert_allclose(path, own.paths[0], atol=1e-6)


@pytest.mark.parametrize("name", ["prm", "reference"])
def test_a_layout_on_a_fixed_scene_is_refused_with_the_planners_message(dual_arm, query, name):
    start, goal, lay = query
    planner = MAKERS[name](dual_arm)
    with pytest.raises(ValueError, match="scene 'dual_arm' has no randomised obstacles: it takes no layout"):
        planner.plan(start, goal, obstacles=lay[0])


@pytest.mark.parametrize("name", MAKERS)
def test_allow_outside_on_a_fixed_scene_plans_as_without_it(dual_arm, name):
    """On a scene without randomised obstacles there is no layout space to leave: every
    planner answers as it does without the flag."""
    qs = make_query_set(dual_arm, 2, seed=0, min_distance=EnvConfig.from_file().goal_tolerance)
    planner = MAKERS[name](dual_arm)
    flagged, plain = (planner.plan(qs.start, qs.goal, allow_outside=a) for a in (True, False))
    assert flagged.success.tolist() == plain.success.tolist()
