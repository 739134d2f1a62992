"""Space-time move checks against a dense check over time, and the step timing against its rule."""

import math

import numpy as np
import pytest
import torch

from mammrl.scene import Scene, load_scene
from mammrl.scene.spacetime import moving_segments_valid, rest_to_rest, scene_step_duration, step_duration
from mammrl.scene.spec import load_scene_config, parse_scene_spec

BAR = {"kind": "sine", "axis": [1, 0, 0], "amplitude": 0.1, "period": 3.0, "phase": [0.0, 2 * math.pi]}


def _moving() -> Scene:
    raw = load_scene_config("dual_arm")
    raw["name"] = "dual_arm_spacetime_test"
    raw["obstacles"][0]["motion"] = dict(BAR)
    return Scene(parse_scene_spec(raw, "moving.yaml"))


def test_rest_to_rest_starts_and_ends_at_rest_within_the_limits():
    u = np.linspace(0, 1, 10001)
    s = rest_to_rest(u)
    assert s[0] == 0 and s[-1] == 1 and np.all(np.diff(s) >= 0)
    v = np.gradient(s, u)
    a = np.gradient(v, u)
    assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3 and v.max() == pytest.approx(2.0, abs=1e-3)
    assert np.abs(a[5:-5]).max() == pytest.approx(4.0, abs=1e-2)  # 4 alpha / T^2 in units of s, u


@pytest.mark.parametrize("alpha,v,a", [(0.3813, 4.817, 5.0), (0.3813, 1.0, 5.0), (0.1, 3.14, 20.0)])
def test_a_step_of_that_duration_keeps_the_joint_limits(alpha, v, a):
    duration = step_duration(alpha, v, a)
    t = np.linspace(0, duration, 20001)
    x = alpha * rest_to_rest(t / duration)
    speed = np.gradient(x, t)
    accel = np.gradient(speed, t)
    assert speed.max() <= v * (1 + 1e-3) and np.abs(accel[5:-5]).max() <= a * (1 + 1e-3)
    # and it is the shortest such time: one of the two limits is reached
    assert speed.max() >= v * (1 - 1e-3) or np.abs(accel[5:-5]).max() >= a * (1 - 1e-2)


def test_no_move_valid_in_space_time_touches_the_moving_bar():
    """Random 0.38-rad moves over one step among the sine bar: every move called valid is free
    at 200 instants densely checked (its configuration at each instant, the bar at that instant);
    the check refuses few free moves; a check at t0 alone lets a colliding move through."""
    scene = _moving()
    gen = np.random.default_rng(0)
    n, duration = 120, step_duration(0.3813, 4.817, 5.0)
    q0 = gen.uniform(scene.joint_low.numpy(), scene.joint_high.numpy(), (n, scene.dof))
    step = gen.normal(size=(n, scene.dof))
    q1 = np.clip(
        q0 + 0.3813 * step / np.linalg.norm(step, axis=1, keepdims=True),
        scene.joint_low.numpy(),
        scene.joint_high.numpy(),
    )
    t0 = gen.uniform(0, 3.0, n)
    phase = gen.uniform(0, 2 * math.pi, (n, 1))
    ok = moving_segments_valid(scene, q0, q1, t0, t0 + duration, phase)

    u = np.linspace(0, 1, 200)
    s = rest_to_rest(u)
    q = (q0[:, None] + s[None, :, None] * (q1 - q0)[:, None]).reshape(-1, scene.dof)
    t = (t0[:, None] + u[None] * duration).reshape(-1)
    rows = scene.obstacles_at(t, np.repeat(phase, len(u), axis=0))
    free = ~scene.in_collision(torch.as_tensor(q), obstacles=torch.as_tensor(rows)).numpy()
    free = free.reshape(n, len(u)).all(1)
    assert not (ok & ~free).any(), "a move called valid meets the bar at some instant"
    assert ok.sum() >= 0.75 * free.sum() and ok.sum() > 0.25 * n

    still = scene.obstacles_at(t0, phase)
    static = scene.segment_valid(
        torch.as_tensor(q0), torch.as_tensor(q1), 0.01, obstacles=torch.as_tensor(still)
    )
    assert (static.numpy() & ~free).any(), "the bar must move enough for the check in time to matter"


def test_bad_moves_are_refused_with_what_is_wrong():
    scene = _moving()
    q = np.zeros((2, scene.dof))
    with pytest.raises(ValueError, match="t0 < t1"):
        moving_segments_valid(scene, q, q, [0.0, 1.0], [0.5, 1.0])
    with pytest.raises(ValueError, match=r"\(S, 6\)"):
        moving_segments_valid(scene, q[:, :4], q[:, :4], 0.0, 0.5)
    static = Scene(parse_scene_spec(load_scene_config("dual_arm"), "dual_arm.yaml"))
    with pytest.raises(ValueError, match="no moving obstacle"):
        moving_segments_valid(static, q, q, 0.0, 0.5)


def test_a_rest_pose_is_free_wherever_the_bar_is():
    scene = _moving()
    gen = torch.Generator().manual_seed(8)
    q = scene.sample_uniform(400, gen)
    rest = scene.rest_valid(q).numpy()
    t = np.linspace(0.0, BAR["period"], 400, endpoint=False)  # the bar's period, densely
    free = np.ones(len(q), dtype=bool)
    for rows in scene.obstacles_at(t):
        free &= scene.is_valid(q, obstacles=torch.as_tensor(rows).expand(len(q), -1, -1)).numpy()
    assert not (rest & ~free).any(), "a rest pose the bar meets"
    assert rest.sum() >= 0.9 * free.sum(), "the margin refuses few poses"
    now = scene.is_valid(q, obstacles=torch.as_tensor(scene.obstacles_at(0.0)).expand(len(q), -1, -1)).numpy()
    assert (now & ~free).any(), "the bar must sweep through poses free at t = 0"
    with pytest.raises(ValueError, match="has no moving obstacle"):
        load_scene("dual_arm_layouts").rest_valid(q)


@pytest.mark.parametrize("name", ["dual_arm_moving", "triple_arm_moving"])
def test_an_arm_at_rest_on_a_rest_pose_is_never_hit(name):
    """The MDP's hit rule (standing still over a step, checked as any timed move) never
    refuses a rest pose, whatever the step's instant and the phases: a start or goal of a
    query among moving obstacles is safe to wait at."""
    scene = load_scene(name)
    gen = torch.Generator().manual_seed(3)
    q = scene.sample_uniform(3000, gen).double().numpy()
    rest = q[scene.rest_valid(q).numpy()]
    assert len(rest) > 100
    rng = np.random.default_rng(0)
    n = len(rest)
    phase = rng.uniform(0, 2 * math.pi, (n, scene.layouts.shape[0]))
    t0 = rng.uniform(0, 10, n)
    duration = scene_step_duration(scene, 0.3813, 0.002)
    assert moving_segments_valid(scene, rest, rest, t0, t0 + duration, phase).all()
