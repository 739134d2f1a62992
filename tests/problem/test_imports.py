"""The planning problem sits below the RL stack: the problem package and the classical
planners import without TorchRL or TensorDict, and every planner checks its queries through
one function."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize(
    "module",
    [
        "mammrl.problem",
        "mammrl.planners.prm",
        "mammrl.planners.ompl",
        "mammrl.planners.reference",
        "mammrl.envs.transition",  # the MDP's step rule, on plain tensors
    ],
)
def test_classical_planners_and_the_problem_import_without_torchrl(module):
    code = (
        f"import sys, {module}\n"
        "rl = sorted(m for m in sys.modules if m.split('.')[0] in ('torchrl', 'tensordict'))\n"
        "assert not rl, rl\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


@pytest.mark.parametrize("package", ["mammrl.planners", "mammrl.envs"])
def test_the_lazy_packages_still_export_every_name(package):
    import importlib

    from mammrl.envs.mammdp import MAMEnv
    from mammrl.planners.policy import PolicyPlanner
    from mammrl.planners.prm import PRMPlanner

    pkg = importlib.import_module(package)
    assert all(hasattr(pkg, name) for name in pkg.__all__)
    if package == "mammrl.planners":
        assert pkg.PolicyPlanner is PolicyPlanner and pkg.PRMPlanner is PRMPlanner
    else:
        assert pkg.MAMEnv is MAMEnv
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        pkg.nope  # noqa: B018


def test_every_planner_refuses_a_bad_query_with_the_one_input_check():
    import numpy as np
    import torch

    from mammrl.planners.ompl import OMPLPlanner
    from mammrl.planners.prm import PRMPlanner
    from mammrl.problem import check_plan_inputs
    from mammrl.scene import load_scene

    scene = load_scene("dual_arm")
    start = scene.joint_high.double() + 1.0  # outside the limits
    goal = torch.zeros(scene.dof, dtype=torch.float64)
    with pytest.raises(ValueError) as expected:
        check_plan_inputs(scene, start, goal, layouts=False)
    assert "plan: start rows [0] are outside the joint limits" in str(expected.value)
    for planner in (PRMPlanner(scene, cache_dir=None, n_samples=2), OMPLPlanner(scene)):
        with pytest.raises(ValueError) as got:
            planner.plan(start, goal)
        assert str(got.value) == str(expected.value), type(planner).__name__
    with pytest.raises(ValueError, match="has no randomised obstacles: it takes no layout"):
        check_plan_inputs(scene, goal, goal, obstacles=np.zeros((1, 9)))


def test_the_input_check_keeps_the_callers_float64_numbers():
    import numpy as np

    from mammrl.problem import check_plan_inputs, make_query_set
    from mammrl.scene import load_scene

    scene = load_scene("dual_arm")
    qs = make_query_set(scene, 3, seed=0, min_distance=0.1)
    start = qs.start.double().numpy() + 1e-12  # below float32's resolution
    checked = check_plan_inputs(scene, start, qs.goal.double().numpy())
    assert checked.start.dtype == scene.dtype and checked.start.shape == (3, scene.dof)
    assert checked.start64.dtype == np.float64 and np.array_equal(checked.start64, start)
    assert checked.obstacles is None and checked.outside is None
