"""The compiled checker: the torch checker's answers (and MuJoCo's), one configuration at a time."""

import numpy as np
import pytest
import torch

from mammrl.scene import load_scene
from mammrl.scene.compiled import CompiledChecker
from mammrl.scene.reference import MujocoChecker
from tests.conftest import REPORT, SCENES


@pytest.mark.parametrize("name", SCENES)
def test_compiled_checker_agrees_with_mujoco_and_torch(name):
    scene = load_scene(name, dtype=torch.float64, compiled=False)
    fast = CompiledChecker(scene)
    q = scene.sample_uniform(10_000, torch.Generator().manual_seed(11))
    ours = ~fast.is_valid(q.numpy())  # inside the limits: invalid means colliding
    assert np.array_equal(ours, scene.in_collision(q).numpy())
    theirs = MujocoChecker(scene.spec).in_collision(q)
    disagree = np.nonzero(ours != theirs)[0]
    REPORT.append(f"compiled vs MuJoCo checker on {name}: {len(disagree)} disagreements of {len(q):,}")
    if len(disagree):
        assert np.all(np.abs(MujocoChecker(scene.spec).min_distance(q[disagree])) < 1e-4)
    assert 0.2 < theirs.mean() < 0.9


@pytest.mark.parametrize("name", ["dual_arm", "quad_arm"])
def test_compiled_segments_match_the_torch_check(name):
    scene = load_scene(name, dtype=torch.float64, compiled=False)
    fast = CompiledChecker(scene)
    g = torch.Generator().manual_seed(12)
    q0 = scene.sample_uniform(600, g)
    q1 = torch.cat([scene.sample_uniform(300, g), q0[:300] + 0.2 * torch.randn(300, scene.dof, generator=g)])
    for certified in (False, True):
        for step in (0.01, 0.1):
            ours = fast.segment_valid(q0.numpy(), q1.numpy(), step, certified=certified)
            assert np.array_equal(ours, scene.segment_valid(q0, q1, step, certified=certified).numpy())
    assert ours.any() and not ours.all()  # both kinds of answer occur
    # limits: an end point outside makes the segment invalid, one on a limit too
    edge = q0[:1].clone()
    edge[0, 0] = scene.joint_high[0]
    assert not fast.segment_valid(q0[1].numpy(), edge[0].numpy(), 0.01)
    assert fast.is_valid(edge).tolist() == [False]


def test_compiled_checker_bad_input(dual_arm):
    fast = CompiledChecker(dual_arm)
    assert isinstance(fast.is_valid(np.zeros(6) + [0, -1.5, 1.5, 0, -1.5, 1.5]), bool)
    with pytest.raises(ValueError, match=r"q must have shape \(N, 6\) or \(6,\), got \(5,\)"):
        fast.is_valid(np.zeros(5))
    with pytest.raises(ValueError, match="q0 contains NaN or inf"):
        fast.segment_valid(np.full(6, np.nan), np.zeros(6), 0.01)
    with pytest.raises(ValueError, match="max_step must be a positive finite number, got 0"):
        fast.segment_valid(np.zeros(6), np.zeros(6), 0)
    with pytest.raises(ValueError, match="q0 and q1 must have the same shape"):
        fast.segment_valid(np.zeros((2, 6)), np.zeros((3, 6)), 0.01)


def test_a_cpu_scene_dispatches_to_the_compiled_checker():
    torch_scene, scene = load_scene("dual_arm", compiled=False), load_scene("dual_arm")
    assert scene.use_compiled and not torch_scene.use_compiled
    g = torch.Generator().manual_seed(13)
    q0, q1 = scene.sample_uniform(200, g), scene.sample_uniform(200, g)
    got = scene.segment_valid(q0, q1, 0.05)
    assert got.dtype == torch.bool and got.shape == (200,)
    assert (got != torch_scene.segment_valid(q0, q1, 0.05)).sum() <= 1  # float64 against float32
    assert torch.equal(scene.is_valid(q0[:5]), torch_scene.is_valid(q0[:5]))


def test_the_compiled_checker_needs_a_cpu_scene():
    from mammrl.scene import load_scene_spec
    from mammrl.scene.scene import Scene

    with pytest.raises(ValueError, match="compiled=True needs a CPU scene"):
        Scene(load_scene_spec("dual_arm"), device="cuda", compiled=True)


def test_certified_segments_refuse_at_the_stack_limit(dual_arm, monkeypatch):
    """The certified bisection's interval stack is finite: an interval that would need a
    slot past it is refused, never accepted unchecked. With room for 2 intervals only the
    whole segment may be halved: the line through the bar and a long free line, whose halves
    both need halving again, are refused by the limit alone; a short free move, certified
    without halving, stays valid. With the normal depth the long free line is valid."""
    import mammrl.scene.compiled as compiled
    from tests.planners.test_prm import GOAL, HOME, START  # the straight line crosses the bar

    fast = CompiledChecker(dual_arm)
    start = np.array(START)
    ends = np.array([GOAL, [-1.0] + HOME[1:] + [0.3] + HOME[1:], [-0.45] + HOME[1:] + HOME])
    starts = np.repeat(start[None], 3, 0)
    assert fast.segment_valid(starts, ends, 1e-3).tolist() == [False, True, True]
    monkeypatch.setattr(compiled, "STACK_DEPTH", 2)
    assert fast.segment_valid(starts, ends, 1e-3).tolist() == [False, False, True]
