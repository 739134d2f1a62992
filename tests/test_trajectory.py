"""Timed trajectories: limits, rest at both ends, safety between samples, repair, export."""

import csv
import math

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from mammrl.envs import EnvConfig, make_query_set
from mammrl.planners import make_prm, validate_paths
from mammrl.scene import load_scene
from mammrl.trajectory import (
    METHODS,
    Trajectory,
    TrajectoryError,
    check_trajectory,
    load_trajectory,
    retime,
    ros_joint_names,
    timed_trajectory,
    trajectory_file,
)


@pytest.fixture(scope="module")
def prm_paths(tmp_path_factory):
    """100 paths of a sparse PRM on dual_arm: their corners make a spline cut into obstacles
    now and then, which the repair must catch."""
    scene = load_scene("dual_arm")
    qs = make_query_set(scene, 100, 0, EnvConfig.from_file().goal_tolerance)
    cfg = OmegaConf.create({"enabled": True, "n_samples": 2000, "k": 10, "seed": 0})
    res = make_prm(scene, cfg, tmp_path_factory.mktemp("cache")).plan(qs.start, qs.goal)
    return scene, [p for p in res.paths if p is not None]


def _assert_executable(scene, path, traj, dt=0.01):
    """The issue's rules, checked here without the module's own checker."""
    v, a = scene.velocity_limits.double().numpy(), scene.acceleration_limits.double().numpy()
    assert (np.abs(traj.velocities) <= v * 1.01).all() and (np.abs(traj.accelerations) <= a * 1.01).all()
    assert np.array_equal(traj.positions[0], path[0]) and np.array_equal(traj.positions[-1], path[-1])
    assert not traj.velocities[0].any() and not traj.velocities[-1].any()
    h = np.diff(traj.times)  # at most dt apart (closer where a waypoint is a sample)
    assert (h > 0).all() and (h <= dt + 1e-12).all() and traj.times[0] == 0
    q = torch.as_tensor(traj.positions, dtype=scene.dtype)
    assert scene.is_valid(q).all() and scene.segment_valid(q[:-1], q[1:], 0.001, certified=False).all()
    # what the positions imply: the mean velocity over an interval and twice the second
    # divided difference (a weighted mean acceleration) stay within the limits too
    slope = np.diff(traj.positions, axis=0) / h[:, None]
    second = 2 * np.diff(slope, axis=0) / (h[1:] + h[:-1])[:, None]
    assert (np.abs(slope) <= v * 1.01).all() and (np.abs(second) <= a * 1.01).all()
    if dt <= 0.01:  # the positions follow the velocities: finite differences agree to first order
        np.testing.assert_allclose(
            np.diff(traj.positions, axis=0),
            0.5 * (traj.velocities[1:] + traj.velocities[:-1]) * h[:, None],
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


def test_ros_export_names_the_joints_as_the_robots_do(tmp_path):
    """An arm type's own joint names (conf/arm_type/ur5e.yaml, panda.yaml): prefixed with the
    arm's name for the virtual arm, as they are for each arm's own message; two UR5e and a
    Panda side by side, timed within their datasheet limits."""
    from mammrl.scene.spec import load_scene_config, parse_scene_spec
    from tests.scene.test_arm_models import DATA

    cfg = load_scene_config(DATA / "scenes" / "single_ur5e.yaml")
    cfg["arm_types"].update(load_scene_config(DATA / "scenes" / "single_panda.yaml")["arm_types"])
    cfg["arms"] = [
        {"name": "left", "type": "ur5e", "pos": [0.0, 0.0, 0.0]},
        {"name": "right", "type": "ur5e", "pos": [0.0, 1.5, 0.0]},
        {"name": "third", "type": "panda", "pos": [1.5, 0.0, 0.0]},
    ]
    scene = load_scene(parse_scene_spec(cfg), dtype=torch.float64)
    ur = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint"]
    ur += ["wrist_3_joint"]
    panda = [f"panda_joint{k}" for k in range(1, 8)]
    names = [f"left_{n}" for n in ur] + [f"right_{n}" for n in ur] + [f"third_{n}" for n in panda]
    assert ros_joint_names(scene) == names
    q = scene.sample_uniform(200, torch.Generator().manual_seed(4))
    a, b = q[scene.is_valid(q)][:2].numpy()  # two free configurations, and the motion between them
    path = np.stack([a, a + 0.02 * (b - a) / np.linalg.norm(b - a)])
    assert validate_paths(scene, [path], 0.01)[0]
    traj = retime(scene, path)
    assert traj.to_ros(scene)["joint_names"] == names
    arms = traj.to_ros(scene, per_arm=True)
    assert arms["right"]["joint_names"] == ur and arms["third"]["joint_names"] == panda
    limits = np.array([j.velocity for j in scene.spec.joint_specs()])
    assert (np.abs(traj.velocities) <= limits + 1e-6).all()


@pytest.mark.parametrize(
    ("name", "message"),
    [("shoulder pan", r"joint.name: name must be an identifier .*'shoulder pan'"), (3, "got 3")],
)
def test_a_bad_joint_name_is_named(name, message):
    from mammrl.scene.spec import load_scene_config, parse_scene_spec
    from tests.scene.test_arm_models import DATA

    cfg = load_scene_config(DATA / "scenes" / "single_ur5e.yaml")
    cfg["arm_types"]["ur5e"]["frames"][1]["joint"]["name"] = name
    with pytest.raises(ValueError, match=message):
        parse_scene_spec(cfg)
    cfg["arm_types"]["ur5e"]["frames"][1]["joint"]["name"] = "shoulder_pan_joint"
    with pytest.raises(ValueError, match=r"duplicate joint names \['shoulder_pan_joint'\]"):
        parse_scene_spec(cfg)


RAISED = [0.0, -2.0, 1.0, 0.0, -2.0, 1.0]  # arms raised, clear of the post and the bar


def _free_path():
    """Three waypoints of a free motion with a corner (arms raised)."""
    q0 = np.array(RAISED)
    return np.stack([q0, q0 + [0.6, 0, 0, -0.3, 0, 0], q0 + [0.6, 0.4, 0, -0.3, 0, 0.2]])


def _rest_to_rest(d, v, a):
    """The closed-form time of a rest-to-rest straight move by d (every joint with limits v
    and a): the slowest joint's trapezoid, or triangle for a short move."""
    x = float(np.abs(d).max())
    return x / v + v / a if x > v * v / a else 2 * math.sqrt(x / a)


@pytest.mark.parametrize("dt", [5.0, 100.0])
def test_any_dt_keeps_every_waypoint_and_the_motion_on_the_path(prm_paths, dt):
    """Issue 23, item 4: samples seconds apart. Stopping at every waypoint samples each one
    at the instant its rest-to-rest moves (closed form, here) reach it, and every sample in
    between lies on its segment: the chords between samples never leave the validated
    path (before, dt = 5 s refused cornered paths as "in collision" at t = 0, and dt = 100 s
    kept only the start and the goal). The spline gives an executable trajectory too."""
    scene, paths = prm_paths
    v, a = (x.double().numpy() for x in (scene.velocity_limits, scene.acceleration_limits))
    assert (v == v[0]).all() and (a == a[0]).all()  # _rest_to_rest's one limit per kind
    ends = [torch.as_tensor(p[[0, -1]], dtype=scene.dtype) for p in paths]
    cornered = [p for p, e in zip(paths, ends, strict=True) if not scene.segment_valid(e[:1], e[1:], 0.01)]
    assert len(cornered) >= 3  # their straight start-to-goal line is blocked: the corners matter
    for path in cornered[:3]:
        seg = retime(scene, path, dt=dt, method="segments")
        rows = [int(np.flatnonzero((seg.positions == w).all(1))[0]) for w in path]
        assert rows == sorted(rows) and not seg.velocities[rows].any()
        moves = [_rest_to_rest(d, v[0], a[0]) for d in np.diff(path, axis=0)]
        np.testing.assert_allclose(seg.times[rows], np.concatenate([[0.0], np.cumsum(moves)]), rtol=1e-9)
        if dt > seg.duration:
            assert len(seg.times) == len(path)  # the samples are the waypoints
        for k in range(len(path) - 1):
            between, d = seg.positions[rows[k] : rows[k + 1] + 1] - path[k], path[k + 1] - path[k]
            u = between @ d / (d @ d)
            assert (u >= -1e-12).all() and (u <= 1 + 1e-12).all()
            np.testing.assert_allclose(between, u[:, None] * d[None], atol=1e-9)
        _assert_executable(scene, path, seg, dt=dt)
        _assert_executable(scene, path, retime(scene, path, dt=dt), dt=dt)


@pytest.mark.parametrize("method", METHODS)
def test_a_path_without_motion_is_one_sample_at_rest(method):
    """Issue 23, item 11: start = goal (the planner's path is the start twice) is a trivial
    trajectory, not an error; a configuration in collision still is one."""
    scene = load_scene("dual_arm")
    q = np.array(RAISED)
    traj = retime(scene, np.stack([q, q, q]), method=method)
    assert traj.times.tolist() == [0.0] and traj.duration == 0.0 and traj.method == method
    np.testing.assert_array_equal(traj.positions, [q])
    assert not traj.velocities.any() and not traj.accelerations.any()
    assert check_trajectory(scene, traj) == {
        "velocity": 0,
        "acceleration": 0,
        "collision": 0,
        "not_at_rest": 0,
    }
    (point,) = traj.to_ros(scene)["points"]
    assert point["positions"] == q.tolist() and point["time_from_start"] == {"sec": 0, "nanosec": 0}
    bar = np.array([math.atan2(0.18, 0.25), -math.pi / 2, math.pi / 2, 0.0, -math.pi / 2, math.pi / 2])
    assert not scene.is_valid(torch.as_tensor(bar, dtype=scene.dtype))
    with pytest.raises(TrajectoryError, match=r"one configuration \[0\.624, -1\.5708.*\] is in collision"):
        retime(scene, np.stack([bar, bar]), method=method)


def test_options_name_the_parameter_and_value_given():
    """Issue 23, item 8: the user's parameter and value (not segment_valid's max_step at a
    tenth of it), a bool is not a number of seconds, numpy floats are numbers."""
    scene, path = load_scene("dual_arm"), _free_path()
    cases = [
        ({"validate_step": -1.0}, r"^validate_step=-1.0 must be a positive number of radians$"),
        ({"validate_step": math.nan}, r"^validate_step=nan must be a positive number of radians$"),
        ({"dt": True}, r"^dt=True must be a positive number of seconds, got a bool$"),
        ({"dt": np.bool_(True)}, r"^dt=np.True_ must be a positive number of seconds, got a bool$"),
        ({"dt": "0.01"}, r"^dt='0.01' must be a positive number of seconds, got a str$"),
        ({"max_repairs": -1}, r"^max_repairs=-1 must be an integer >= 0$"),
        ({"max_repairs": 1.5}, r"^max_repairs=1.5 must be an integer >= 0$"),
    ]
    for options, message in cases:
        with pytest.raises(ValueError, match=message):
            retime(scene, path, **options)
    with pytest.raises(ValueError, match=r"^validate_step=0 must be a positive number of radians$"):
        check_trajectory(scene, retime(scene, path), validate_step=0)
    f32 = retime(scene, path, dt=np.float32(0.01), validate_step=np.float64(0.01), max_repairs=np.int64(2))
    same = retime(scene, path, dt=float(np.float32(0.01)))
    np.testing.assert_array_equal(f32.times, same.times)
    np.testing.assert_array_equal(f32.positions, same.positions)
    assert np.diff(f32.times).max() == pytest.approx(0.01, abs=1e-8)


def test_the_spline_falls_back_to_segments_when_toppra_finds_nothing(monkeypatch):
    """TOPP-RA returning no parameterization: one try (repairs cannot help), then the path
    stopping at every waypoint, exactly what method="segments" gives."""
    from toppra import algorithm

    scene, path = load_scene("dual_arm"), _free_path()
    expected = retime(scene, path, method="segments")
    calls = []

    def nothing(self, *args, **kwargs):
        calls.append(args)
        return None

    monkeypatch.setattr(algorithm.TOPPRA, "compute_trajectory", nothing)
    traj = retime(scene, path)
    assert len(calls) == 1 and traj.method == "segments" and traj.repairs == 0
    for key in ("times", "positions", "velocities", "accelerations"):
        np.testing.assert_array_equal(getattr(traj, key), getattr(expected, key))


def test_load_trajectory_reads_both_layouts_and_names_what_is_wrong(tmp_path):
    """load_trajectory: the virtual arm's and the per-arm file give the same trajectory; a
    missing, foreign or malformed file, an index out of range, a query without a trajectory,
    another geometry and another joint count are each one ValueError naming the problem."""
    import json

    scene = load_scene("dual_arm")
    traj = retime(scene, _free_path())
    files = {}
    for per_arm in (False, True):
        data = trajectory_file(scene, [traj, None], per_arm, reasons=["", "scripted"], dt=0.01)
        files[per_arm] = tmp_path / f"{per_arm}.json"
        files[per_arm].write_text(json.dumps(data))
        got_scene, got = load_trajectory(files[per_arm], 0)
        assert got_scene.name == "dual_arm" and got.method == traj.method
        for key in ("positions", "velocities", "accelerations"):
            np.testing.assert_array_equal(getattr(got, key), getattr(traj, key))
        np.testing.assert_allclose(got.times, traj.times, atol=1e-9)
    good = json.loads(files[False].read_text())

    def variant(name, change):
        data = json.loads(json.dumps(good))
        change(data)
        (tmp_path / name).write_text(json.dumps(data))
        return tmp_path / name

    (tmp_path / "text.json").write_text("not json")
    cases = [
        (tmp_path / "none.json", 0, FileNotFoundError, "trajectory file .*none.json' does not exist"),
        (tmp_path / "text.json", 0, ValueError, "text.json is not JSON"),
        (
            variant("noformat.json", lambda d: d.pop("format")),
            0,
            ValueError,
            "was not written by mammrl.plan",
        ),
        (files[False], 2, ValueError, r"--index 2 is out of range: .* holds 2 trajectory\(ies\)"),
        (files[False], -1, ValueError, r"--index -1 is out of range"),
        (files[True], 1, ValueError, r"query 1 has no trajectory \(scripted\)"),
        (
            variant("noscene.json", lambda d: d.pop("scene")),
            0,
            ValueError,
            "malformed \\(KeyError: 'scene'\\)",
        ),
        (
            variant("geometry.json", lambda d: d.update(scene_fingerprint="0" * 16)),
            0,
            ValueError,
            "written for another geometry of scene 'dual_arm' \\(fingerprint 0000000000000000",
        ),
        (
            variant("joints.json", lambda d: (d.update(scene="triple_arm"), d.pop("scene_fingerprint"))),
            0,
            ValueError,
            "query 0 has 6 joints, triple_arm 9",
        ),
    ]
    for path, index, kind, message in cases:
        with pytest.raises(kind, match=message):
            load_trajectory(path, index)


def test_a_timed_plan_keeps_its_clock_and_the_limits():
    """A plan among moving obstacles is exported on its own times: at rest at each waypoint at
    its instant, constant acceleration then deceleration in between (the space-time check's
    profile), within the limits."""
    scene = load_scene("dual_arm_moving")
    gen = np.random.default_rng(3)
    low, high = scene.joint_low.numpy(), scene.joint_high.numpy()
    path = np.clip(
        np.cumsum(gen.normal(0, 0.2, (5, scene.dof)), axis=0) + (low + high) / 2, low + 0.01, high - 0.01
    )
    v, a = scene.velocity_limits.double().numpy(), scene.acceleration_limits.double().numpy()
    d = np.abs(np.diff(path, axis=0))
    shortest = np.maximum(2 * np.sqrt(d / a), 2 * d / v).max(1)
    times = np.concatenate([[0.0], np.cumsum(shortest * np.array([1.0, 1.5, 1.0, 3.0]))])
    traj = timed_trajectory(scene, path, times, dt=0.013)
    at = np.searchsorted(traj.times, times)
    np.testing.assert_allclose(traj.times[at], times, atol=1e-12)
    np.testing.assert_array_equal(traj.positions[at], path)
    assert np.abs(traj.velocities[at]).max() == 0.0
    assert (np.abs(traj.velocities) <= v * (1 + 1e-9)).all() and (
        np.abs(traj.accelerations) <= a * (1 + 1e-9)
    ).all()
    k, tau = 1, 0.3  # 30% into the second move: 2 u^2 of the way
    t = times[k] + tau * (times[k + 1] - times[k])
    q = np.array([np.interp(t, traj.times, traj.positions[:, j]) for j in range(scene.dof)])
    np.testing.assert_allclose(q, path[k] + 2 * tau**2 * (path[k + 1] - path[k]), atol=2e-3)
    with pytest.raises(TrajectoryError, match="move 2 .* faster than the joint limits"):
        timed_trajectory(scene, path, np.concatenate([times[:3], times[3:] - 0.5 * (times[3] - times[2])]))
    with pytest.raises(TrajectoryError, match="increasing finite seconds"):
        timed_trajectory(scene, path, times[::-1])
