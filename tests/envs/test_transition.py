"""The MAMMDP's step rule (mammrl.envs.transition) against the MDP's rules written out here."""

import math

import numpy as np
import pytest
import torch

from mammrl.envs.transition import (
    goal_reached,
    goal_reward,
    keyed_noise,
    move_valid,
    project,
    propose,
    segments_valid,
    settle,
    step_length,
    truncated,
)
from mammrl.problem.sampling import keyed_normal
from mammrl.scene import load_scene

HOME = [0.0, -math.pi / 2, math.pi / 2]
FREE_START = [-0.5] + HOME[1:] + HOME  # arm 1 turned away from the bar, arm 2 at home
ALPHA = 0.3813


@pytest.fixture(scope="module")
def scene():
    return load_scene("dual_arm", dtype=torch.float64)


def row(values):
    return torch.tensor([values], dtype=torch.float64)


def test_an_action_of_norm_three_moves_alpha_and_a_short_one_its_own_length():
    q = torch.zeros(2, 6, dtype=torch.float64)
    a = torch.tensor([[3.0, 0, 0, 0, 0, 0], [0.1, 0.2, 0, 0, 0, -0.2]], dtype=torch.float64)
    step = propose(q, a, ALPHA) - q
    assert torch.linalg.vector_norm(step[0]).item() == pytest.approx(ALPHA)  # projected onto the ball
    assert step[0, 0].item() == pytest.approx(ALPHA)  # in the action's direction
    torch.testing.assert_close(step[1], ALPHA * a[1])  # inside the ball: unchanged
    torch.testing.assert_close(project(a)[1], a[1])
    assert torch.linalg.vector_norm(project(5 * torch.ones(1, 6)), dim=-1).item() == pytest.approx(1.0)


def test_noise_is_scaled_by_noise_std_and_required_when_on():
    q = torch.zeros(1, 6, dtype=torch.float64)
    a = row([0.5, 0, 0, 0, 0, 0])
    noise = row([1.0, -2.0, 0.5, 0, 3.0, 0])
    got = propose(q, a, ALPHA, 0.01, noise)
    expected = row([0.5 * ALPHA + 0.01, -0.02, 0.005, 0, 0.03, 0])
    torch.testing.assert_close(got, expected)
    torch.testing.assert_close(propose(q, a, ALPHA, 0.0, noise), ALPHA * a)  # off: no noise
    with pytest.raises(ValueError, match="noise_std=0.01 > 0 needs the noise draws"):
        propose(q, a, ALPHA, 0.01, None)


def test_keyed_noise_is_draw_2t_of_each_rows_own_stream():
    keys = np.array([7, 11, 13], dtype=np.uint64)
    got = keyed_noise(keys, np.array([0, 4, 9]), 6, "cpu", torch.float64)
    for i, t in enumerate([0, 4, 9]):  # each row alone, at its own step
        torch.testing.assert_close(got[i], torch.from_numpy(keyed_normal(keys[i : i + 1], 2 * t, 6)[0]))
    same_t = keyed_noise(keys, 4, 6, "cpu", torch.float32)
    assert same_t.dtype == torch.float32
    torch.testing.assert_close(same_t[1], got[1].float())
    assert not torch.equal(same_t[0], same_t[1])  # rows draw from their own streams


@pytest.mark.parametrize("compiled", [False, True])
def test_a_move_into_the_bar_is_refused_and_the_robot_stays(scene, compiled):
    # arm 1 sweeps q1 from -0.5 to 1.6: both ends free, the gripper crosses the bar between
    q = row(FREE_START)
    q_hat = q.clone()
    q_hat[0, 0] = 1.6
    assert scene.is_valid(q).item() and scene.is_valid(q_hat).item()
    mid = q.clone()
    mid[0, 0] = 0.55
    assert scene.in_collision(mid).item()
    ok = move_valid(scene, q, q_hat, 5, compiled=compiled)
    assert ok.tolist() == [False]
    torch.testing.assert_close(settle(q, q_hat, ok), q)
    assert step_length(q, q_hat, ok).item() == 0.0
    # the end point alone (substeps=1) lets it through; the certified segment refuses it again
    assert move_valid(scene, q, q_hat, 1, compiled=compiled).tolist() == [True]
    assert move_valid(scene, q, q_hat, 1, 0.01, compiled=compiled).tolist() == [False]
    assert move_valid(scene, q, q_hat, 1, 0.01, points=False, compiled=compiled).tolist() == [False]


@pytest.mark.parametrize("compiled", [False, True])
def test_a_move_leaving_the_limits_is_refused(scene, compiled):
    high = scene.joint_high[0].item()
    q = row([high - 0.1] + FREE_START[1:])
    out, back = q.clone(), q.clone()
    out[0, 0], back[0, 0] = high + 0.2, high - 0.3
    assert move_valid(scene, q, out, 5, compiled=compiled).tolist() == [False]
    assert move_valid(scene, q, back, 5, compiled=compiled).tolist() == [True]
    on_limit = q.clone()
    on_limit[0, 0] = high  # strict: a value on a limit is outside
    assert move_valid(scene, q, on_limit, 5, compiled=compiled).tolist() == [False]
    ok = torch.tensor([True])
    torch.testing.assert_close(settle(q, back, ok), back)
    assert step_length(q, back, ok).item() == pytest.approx(0.2)


def test_move_valid_is_every_substep_point_valid_on_random_moves(scene):
    """The rule written out: points q + k / K (q_hat - q), k = 1..K, each valid; the staged
    torch check and the compiled one both give it, and the certified segment refuses a subset."""
    g = torch.Generator().manual_seed(4)
    q = scene.sample_uniform(4000, g)
    q = q[scene.is_valid(q)][:300]
    q_hat = q + 0.6 * torch.randn(q.shape, generator=g, dtype=q.dtype)
    substeps = 5
    expected = torch.ones(len(q), dtype=torch.bool)
    for k in range(1, substeps + 1):
        expected &= scene.is_valid(q + k / substeps * (q_hat - q))
    assert 0.1 < expected.float().mean() < 0.9  # both kinds of move occur
    for compiled in (False, True):
        assert move_valid(scene, q, q_hat, substeps, compiled=compiled).tolist() == expected.tolist()
        exact = move_valid(scene, q, q_hat, substeps, 0.01, compiled=compiled)
        alone = move_valid(scene, q, q_hat, substeps, 0.01, points=False, compiled=compiled)
        certified = scene.segment_valid(q, q_hat, 0.01)
        assert exact.tolist() == (expected & certified).tolist()
        assert alone.tolist() == certified.tolist() == segments_valid(scene, q, q_hat, 0.01).tolist()
    assert not (certified & ~expected).any()  # a certified segment has valid points


def test_move_valid_checks_each_rows_own_layout():
    scene = load_scene("dual_arm_layouts", dtype=torch.float64)
    lay = torch.from_numpy(scene.sample_layouts(200, seed=2)).to(torch.float64)
    g = torch.Generator().manual_seed(5)
    q = scene.sample_uniform(200, g)
    q_hat = q + 0.4 * torch.randn(q.shape, generator=g, dtype=q.dtype)
    expected = torch.ones(len(q), dtype=torch.bool)
    for k in range(1, 4):
        expected &= scene.is_valid(q + k / 3 * (q_hat - q), obstacles=lay)
    nominal = move_valid(scene, q, q_hat, 3, compiled=False)
    for compiled in (False, True):
        assert move_valid(scene, q, q_hat, 3, layout=lay, compiled=compiled).tolist() == expected.tolist()
    assert nominal.tolist() != expected.tolist()  # the layouts matter


def test_points_false_needs_an_exact_step(scene):
    q = row(FREE_START)
    with pytest.raises(ValueError, match="points=False checks the certified segment alone"):
        move_valid(scene, q, q, 5, points=False)


def test_goal_within_tolerance_gives_reward_zero_and_terminates():
    tol = 0.2 * ALPHA
    goal = torch.zeros(3, 6, dtype=torch.float64)
    q = torch.zeros(3, 6, dtype=torch.float64)
    q[0, 0], q[1, 1], q[2, 2] = 0.5 * tol, tol, 1.01 * tol  # inside, on the boundary, outside
    reached = goal_reached(q, goal, tol)
    assert reached.tolist() == [True, True, False]
    assert goal_reward(reached).tolist() == [0.0, 0.0, -1.0]
    assert goal_reward(reached, torch.float64).dtype == torch.float64
    steps = torch.tensor([100, 100, 99])
    assert truncated(steps, 100, reached).tolist() == [False, False, False]  # reached: terminated
    assert truncated(torch.tensor([100, 100, 100]), 100, reached).tolist() == [False, False, True]
