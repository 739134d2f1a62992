"""Timed trajectories: limits, rest at both ends, safety between samples, repair, export."""

import csv
import math

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from mammrl.envs import EnvConfig, make_query_set
from mammrl.planners import make_prm
from mammrl.scene import load_scene
from mammrl.trajectory import Trajectory, TrajectoryError, check_trajectory, retime, ros_joint_names


@pytest.fixture(scope="module")
def prm_paths(tmp_path_factory):
    """100 paths of a sparse PRM on dual_arm: their corners make a spline cut into obstacles
    now and then, which the repair must catch."""
    scene = load_scene("dual_arm")
    qs = make_query_set(scene, 100, 0, EnvConfig.from_file().goal_tolerance)
    cfg = OmegaConf.create({"enabled": True, "n_samples": 2000, "k": 10, "seed": 0})
    res = make_prm(scene, cfg, tmp_path_factory.mktemp("cache")).plan(qs.start, qs.goal)
    return scene, [p for p in res.paths if p is not None]


def _assert_executable(scene, path, traj):
    """The issue's rules, checked here without the module's own checker."""
    v, a = scene.velocity_limits.double().numpy(), scene.acceleration_limits.double().numpy()
    assert (np.abs(traj.velocities) <= v * 1.01).all() and (np.abs(traj.accelerations) <= a * 1.01).all()
    assert np.array_equal(traj.positions[0], path[0]) and np.array_equal(traj.positions[-1], path[-1])
    assert not traj.velocities[0].any() and not traj.velocities[-1].any()
    dt = np.diff(traj.times)
    assert (dt > 0).all() and (dt <= 0.01 + 1e-12).all() and traj.times[0] == 0
    q = torch.as_tensor(traj.positions, dtype=scene.dtype)
    assert scene.is_valid(q).all() and scene.segment_valid(q[:-1], q[1:], 0.001, certified=False).all()
    # what the positions imply: the mean velocity over an interval and twice the second
    # divided difference (a weighted mean acceleration) stay within the limits too
    slope = np.diff(traj.positions, axis=0) / dt[:, None]
    second = 2 * np.diff(slope, axis=0) / (dt[1:] + dt[:-1])[:, None]
    assert (np.abs(slope) <= v * 1.01).all() and (np.abs(second) <= a * 1.01).all()
    # the positions follow the velocities: finite differences agree to first order
    np.testing.assert_allclose(
        np.diff(traj.positions, axis=0),
        0.5 * (traj.velocities[1:] + traj.velocities[:-1]) * dt[:, None],
        atol=2e-3,
    )


@pytest.mark.parametrize("method", ["spline", "segments"])
def test_prm_paths_time_within_the_limits_and_stay_collision_free(prm_paths, method):
    scene, paths = prm_paths
    trajs = [retime(scene, p, method=method) for p in paths]
    for p, t in zip(paths, trajs, strict=True):
        _assert_executable(scene, p, t)
        assert check_trajectory(scene, t) == {
            "velocity": 0,
            "acceleration": 0,
            "collision": 0,
            "not_at_rest": 0,
        }
    if method == "spline":
        repaired = [t for t in trajs if t.repairs]
        assert repaired and all(t.method == "spline" for t in trajs)  # repaired, none fell back
        # without repairs those paths fall back to stopping at every waypoint, which takes longer
        i = next(i for i, t in enumerate(trajs) if t.repairs)
        plain = retime(scene, paths[i], max_repairs=0)
        assert plain.method == "segments" and plain.duration > trajs[i].duration
    else:
        assert all(t.method == "segments" for t in trajs)


def test_the_repair_is_needed(prm_paths):
    """Paths whose plain spline cuts a corner into an obstacle: the repaired trajectory
    passes, and the one-shot spline (checked here directly, by dense points) would not have."""
    from mammrl.trajectory import _spline

    scene, paths = prm_paths
    v, a = scene.velocity_limits.double().numpy(), scene.acceleration_limits.double().numpy()

    def clips(path):
        q = torch.as_tensor(_spline(path, v, a, 0.01, 0).positions, dtype=scene.dtype)
        return not (
            scene.is_valid(q).all() and scene.segment_valid(q[:-1], q[1:], 0.001, certified=False).all()
        )

    bad = [p for p in paths if clips(p)]
    assert bad  # the sparse roadmap's corners do make a spline cut into obstacles
    for path in bad:
        traj = retime(scene, path)
        assert traj.repairs > 0
        _assert_executable(scene, path, traj)


def test_a_straight_move_is_time_optimal():
    """One segment: the closed-form rest-to-rest move (segments) and TOPP-RA on the same
    line (spline through two points) agree, and the duration is the textbook one for the
    slowest joint: a trapezoid (cruising at the velocity limit), or a triangle when the move
    is short."""
    scene = load_scene("dual_arm")
    q0 = torch.tensor([0.0, -2.0, 1.0, 0.0, -2.0, 1.0], dtype=torch.float64)  # arms raised: the move is free
    for dist, v in ((2.0, 4.817), (0.2, 4.817), (2.0, 1.0)):  # triangles (v²/a = 4.6 rad), a trapezoid
        scene.velocity_limits = torch.full((6,), v)
        q1 = q0.clone()
        q1[0] += dist
        q1[3] -= dist / 2
        path = torch.stack([q0, q1]).numpy()
        seg, spl = retime(scene, path, method="segments"), retime(scene, path, method="spline")
        a = 5.0
        _assert_executable(scene, path, seg)
        expected = dist / v + v / a if dist > v * v / a else 2 * math.sqrt(dist / a)
        assert seg.duration == pytest.approx(expected, abs=1e-9)
        assert spl.duration == pytest.approx(expected, rel=0.05)  # TOPP-RA on its grid
        assert np.abs(seg.velocities[:, 0]).max() == pytest.approx(min(v, math.sqrt(a * dist)), rel=0.02)


@pytest.mark.parametrize(
    "path,message",
    [
        (np.zeros((3, 5)), r"shape \(L, 6\) for scene 'dual_arm', got \(3, 5\)"),
        (np.array([[0.0, -1.6, 1.6, 0.0, -1.6, 1.6]]), "at least 2 waypoints"),
        (
            np.array([[0.0, -1.6, 1.6, 0.0, -1.6, 1.6], [0.0, -1.6, np.nan, 0.0, -1.6, 1.6]]),
            "waypoint 1 is not finite",
        ),
        (
            np.array([[0.0, -1.6, 1.6, 0.0, -1.6, 1.6], [0.0, -1.6, 1.6, 3.0, -1.6, 1.6]]),
            r"waypoint 1 is outside the joint limits: arm2/F0 = 3 not in \(-2.44346, 2.44346\)",
        ),
        (  # on a limit is outside, as for scene.within_limits (not "in collision")
            np.array([[0.0, -1.6, 1.6, 0.0, -1.6, 1.6], [0.0, -np.pi, 1.6, 0.0, -1.6, 1.6]]),
            r"waypoint 1 is outside the joint limits: arm1/F1 = -3.14159 not in \(-3.14159, -0.785398\)",
        ),
        (np.array([[0.0, -1.6, 1.6, 0.0, -1.6, 1.6]] * 3), "no motion"),
        ([["a"] * 6] * 2, "array of numbers"),
    ],
)
def test_bad_paths_are_clear_errors(path, message):
    with pytest.raises(TrajectoryError, match=message):
        retime(load_scene("dual_arm"), path)


def test_a_path_in_collision_cannot_be_timed_and_bad_options_are_named():
    scene = load_scene("dual_arm")
    qs = make_query_set(scene, 200, 0, EnvConfig.from_file().goal_tolerance)
    blocked = ~scene.segment_valid(qs.start, qs.goal, 0.01)
    i = int(torch.nonzero(blocked)[0])
    with pytest.raises(TrajectoryError, match="not collision-free at validate_step=0.01"):
        retime(scene, torch.stack([qs.start[i], qs.goal[i]]))
    with pytest.raises(ValueError, match="method 'smooth' is unknown"):
        retime(scene, torch.stack([qs.start[0], qs.goal[0]]), method="smooth")
    with pytest.raises(ValueError, match="dt=0 must be a positive"):
        retime(scene, torch.stack([qs.start[0], qs.goal[0]]), dt=0)


def test_ros_and_csv_export(tmp_path, prm_paths):
    scene, paths = prm_paths
    traj = retime(scene, paths[0])
    msg = traj.to_ros(scene)
    assert (
        msg["joint_names"]
        == ros_joint_names(scene)
        == [f"arm{i}_joint{k}" for i in (1, 2) for k in (1, 2, 3)]
    )
    assert len(msg["points"]) == len(traj.times)
    last = msg["points"][-1]["time_from_start"]
    assert last["sec"] + last["nanosec"] * 1e-9 == pytest.approx(traj.duration, abs=1e-9)
    assert all(0 <= p["time_from_start"]["nanosec"] < 10**9 for p in msg["points"])
    back = Trajectory.from_ros(msg)
    np.testing.assert_allclose(back.times, traj.times, atol=1e-9)
    for key in ("positions", "velocities", "accelerations"):
        np.testing.assert_array_equal(getattr(back, key), getattr(traj, key))
    arms = traj.to_ros(scene, per_arm=True)
    assert list(arms) == ["arm1", "arm2"] and arms["arm2"]["joint_names"] == ["joint1", "joint2", "joint3"]
    assert arms["arm2"]["points"][5]["positions"] == traj.positions[5, 3:].tolist()
    out = traj.write_csv(tmp_path / "t.csv", scene, query=0)
    retime(scene, paths[1]).write_csv(out, scene, query=1, append=True)
    rows = list(csv.DictReader(open(out)))
    assert len(rows) == len(traj.times) + len(retime(scene, paths[1]).times)
    assert float(rows[3]["arm1_joint2_vel"]) == traj.velocities[3, 1] and rows[-1]["query"] == "1"
