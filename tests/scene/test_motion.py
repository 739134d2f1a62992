"""Moving obstacles: the paths against closed forms, velocities against finite differences,
the envelope and speed bounds against dense samples, and the scene file's checks."""

import copy
import math

import numpy as np
import pytest
import torch
from scipy.linalg import expm

from mammrl.scene import Scene
from mammrl.scene.layouts import MOVING_MARGIN, LayoutError
from mammrl.scene.spec import SceneError, load_scene_config, parse_scene_spec

SINE = {"kind": "sine", "axis": [1, 2, 0], "amplitude": 0.08, "period": 4.0, "phase": [0.0, 2 * math.pi]}
CIRCLE = {"kind": "circle", "axis": [0.3, 0.0, 1.0], "pivot": [0.25, 0.1, 0.2], "period": 3.0, "phase": 0.5}


def _raw(motion: dict) -> dict:
    """The paper's scene with its bar moving."""
    raw = load_scene_config("dual_arm")
    raw["name"] = "dual_arm_moving_test"
    raw["obstacles"][0]["motion"] = copy.deepcopy(motion)
    return raw


def _scene(motion: dict) -> Scene:
    return Scene(parse_scene_spec(_raw(motion), "moving.yaml"))


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """The rotation by ``angle`` about the unit ``axis``, as the exponential of its skew matrix."""
    x, y, z = axis
    return expm(angle * np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]]))


def test_the_paths_are_the_closed_forms():
    t = np.linspace(-1.0, 7.0, 41)
    phase = np.full((len(t), 1), 1.3)
    sine, circle = _scene(SINE), _scene(CIRCLE)
    centre = np.array([0.25, 0.18, 0.5])
    n = np.array(SINE["axis"]) / np.linalg.norm(SINE["axis"])
    want = centre + np.outer(0.08 * np.sin(2 * math.pi * t / 4.0 + 1.3), n)
    got = sine.obstacles_at(t, phase)
    np.testing.assert_allclose(got[:, 0, 0:3], want, atol=1e-12)
    np.testing.assert_array_equal(got[:, 0, 3:], np.tile([0.05, 0.05, 1.0, 0, 0, 0], (len(t), 1)))

    n = np.array(CIRCLE["axis"]) / np.linalg.norm(CIRCLE["axis"])
    pivot = np.array(CIRCLE["pivot"])
    want = [pivot + _rotation(n, 2 * math.pi * ti / 3.0 + 1.3) @ (centre - pivot) for ti in t]
    np.testing.assert_allclose(circle.obstacles_at(t, phase)[:, 0, 0:3], want, atol=1e-12)
    # the file's pose at t = 0 with phase 0; the nominal phase is the range's low end
    np.testing.assert_allclose(circle.obstacles_at(0.0, [0.0])[0, 0, 0:3], centre, atol=1e-15)
    np.testing.assert_allclose(circle.obstacles_at(0.0), circle.obstacles_at(0.0, [0.5]))


@pytest.mark.parametrize("motion", [SINE, CIRCLE], ids=["sine", "circle"])
def test_one_episode_in_closed_form_is_the_batched_path(motion):
    scene = _scene(motion)
    t = np.linspace(-2.0, 9.0, 23)
    episode = scene.layouts.episode([2.1])
    np.testing.assert_allclose(episode(t), scene.obstacles_at(t, np.full((len(t), 1), 2.1)), atol=1e-12)
    np.testing.assert_allclose(episode(0.7)[0, 0, 0:3], _closed_form(motion, 0.7, 2.1), atol=1e-12)
    with pytest.raises(LayoutError, match="one episode takes one phase row"):
        scene.layouts.episode(np.zeros((3, 1)))


def _closed_form(motion: dict, t: float, phase: float) -> np.ndarray:
    centre = np.array([0.25, 0.18, 0.5])
    n = np.array(motion["axis"]) / np.linalg.norm(motion["axis"])
    u = 2 * math.pi * t / motion["period"] + phase
    if motion["kind"] == "sine":
        return centre + motion["amplitude"] * math.sin(u) * n
    pivot = np.array(motion["pivot"])
    return pivot + _rotation(n, u) @ (centre - pivot)


@pytest.mark.parametrize("motion", [SINE, CIRCLE], ids=["sine", "circle"])
def test_velocities_bounds_and_envelope_hold_along_the_path(motion):
    scene = _scene(motion)
    space, spec = scene.layouts, scene.spec.obstacles[0].motion
    t = np.linspace(0.0, motion["period"], 2001)
    phase = np.full((len(t), 1), 0.7)
    h = 1e-6
    diff = (scene.obstacles_at(t + h, phase) - scene.obstacles_at(t - h, phase))[:, 0, 0:3] / (2 * h)
    v = space.velocities(t, phase).numpy()[:, 0]
    np.testing.assert_allclose(v, diff, atol=1e-7)
    speed = np.linalg.norm(v, axis=-1)
    bound = spec.max_speed((0.25, 0.18, 0.5))
    assert speed.max() <= bound + 1e-12 and speed.max() >= bound * (1 - 1e-5)
    path = scene.obstacles_at(t, phase)[:, 0, 0:3]
    assert np.all(path >= space.low[0, 0:3] - 1e-12) and np.all(path <= space.high[0, 0:3] + 1e-12)
    np.testing.assert_allclose(path.min(0), space.low[0, 0:3], atol=1e-6)  # the box is tight
    np.testing.assert_allclose(path.max(0), space.high[0, 0:3], atol=1e-6)
    assert not space.outside(torch.as_tensor(scene.obstacles_at(t, phase))).any()


def test_drawn_layouts_lie_on_the_path_with_drawn_phases():
    scene = _scene(SINE)
    drawn = scene.sample_layouts(2000, seed=3)
    n = np.array(SINE["axis"]) / np.linalg.norm(SINE["axis"])
    offset = drawn[:, 0, 0:3] - np.array([0.25, 0.18, 0.5])
    along = offset @ n
    np.testing.assert_allclose(offset, np.outer(along, n), atol=1e-12)  # on the line
    assert np.abs(along).max() <= 0.08 + 1e-12
    # a uniform phase puts the box at amplitude * sin(u): its distribution's quartiles are known
    np.testing.assert_allclose(np.quantile(along / 0.08, [0.25, 0.5, 0.75]), [-0.7071, 0, 0.7071], atol=0.05)
    phases = scene.layouts.sample_phases(5000, torch.Generator().manual_seed(0)).numpy()
    assert phases.min() >= 0 and phases.max() <= 2 * math.pi and abs(phases.mean() - math.pi) < 0.1


def test_the_checker_sees_the_obstacle_where_it_is():
    """One configuration, the bar swept across it: in collision exactly when the checker of the
    fixed scene at that instant says so."""
    scene = _scene({"kind": "sine", "axis": [0, 1, 0], "amplitude": 0.15, "period": 2.0})
    q = torch.zeros(1, scene.dof)
    t = np.linspace(0.0, 2.0, 41)
    layouts = scene.obstacles_at(t)
    moving = scene.in_collision(q.expand(len(t), -1), obstacles=layouts)
    fixed = [bool(scene.with_obstacles(layouts[i]).in_collision(q)[0]) for i in range(len(t))]
    assert moving.tolist() == fixed
    assert 0 < sum(fixed) < len(t)  # the sweep both meets and misses the arms


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda m: m.update(period=0), r"obstacles\[0\]\.motion\.period: must be > 0, got 0"),
        (lambda m: m.update(period=-2.0), r"motion\.period: must be > 0"),
        (
            lambda m: m.update(kind="zigzag"),
            r"kind: unknown kind 'zigzag'; expected one of \['sine', 'circle'\]",
        ),
        (lambda m: m.update(amplitude=float("nan")), r"motion\.amplitude: value must be finite"),
        (lambda m: m.update(phase=[1.0, float("nan")]), r"motion\.phase: values must be finite"),
        (lambda m: m.update(phase=[2.0, 1.0]), r"motion\.phase: expected \[low, high\] with low <= high"),
        (lambda m: m.update(axis=[0, 0, 0]), r"motion\.axis: expected a non-zero direction"),
        (lambda m: m.update(pivot=[0, 0, 0]), r"motion\.pivot: a 'sine' motion takes no 'pivot'"),
        (lambda m: m.pop("amplitude"), r"motion: missing field 'amplitude'"),
        (lambda m: m.update(speed=1.0), r"motion: unknown key 'speed'"),
    ],
)
def test_bad_motions_are_errors_naming_the_field(change, message):
    motion = copy.deepcopy(SINE)
    change(motion)
    with pytest.raises(SceneError, match=message):
        parse_scene_spec(_raw(motion), "moving.yaml")


def test_a_moving_obstacle_is_neither_drawn_nor_turned_by_a_matrix():
    raw = _raw(SINE)
    raw["obstacles"][0]["random"] = {"x": [0.2, 0.3]}
    with pytest.raises(SceneError, match=r"obstacles\[0\]: an obstacle either moves .* or is drawn"):
        parse_scene_spec(raw, "moving.yaml")
    raw = _raw(SINE)
    raw["obstacles"][0]["rot"] = np.eye(3).tolist()
    with pytest.raises(SceneError, match=r"gives its orientation as 'rpy'"):
        parse_scene_spec(raw, "moving.yaml")
    with pytest.raises(SceneError, match=r"motion\.pivot: the centre .* lies on the orbit's axis"):
        parse_scene_spec(_raw({**CIRCLE, "pivot": [0.25, 0.18, 0.0], "axis": [0, 0, 1]}), "moving.yaml")


def test_bad_times_and_phases_are_errors():
    scene = _scene(SINE)
    with pytest.raises(LayoutError, match=r"t must be finite times"):
        scene.obstacles_at([0.0, float("nan")])
    with pytest.raises(LayoutError, match=r"phase must be finite angles .* \(1,\) or \(B, 1\).*got \(1, 2\)"):
        scene.obstacles_at(0.0, [0.0, 1.0])
    with pytest.raises(LayoutError, match=r"t \(3\), phase \(2\) and layout must each give one value or one"):
        scene.obstacles_at([0.0, 1.0, 2.0], [[0.0], [1.0]])


def test_a_fixed_scene_has_no_obstacles_in_time(dual_arm):
    with pytest.raises(LayoutError, match="'dual_arm' has no randomised obstacles.*'motion:'"):
        dual_arm.obstacles_at(0.0)


def test_pair_culling_holds_wherever_the_obstacle_is():
    """Every pair the fixed scene of some instant can bring into contact (a moving box grown by
    the margin a check over time may add) is live in the moving scene."""
    scene = _scene({"kind": "circle", "axis": [0, 0, 1], "pivot": [0.25, 0.1, 0.0], "period": 2.0})
    live = set(scene.live_pairs)
    grown = scene.obstacles_at(np.linspace(0.0, 2.0, 17))
    grown[:, 0, 3:6] += 2 * MOVING_MARGIN
    seen = set()
    for layout in grown:
        seen |= set(scene.with_obstacles(layout).live_pairs)
    assert seen <= live
    # the orbit takes the bar where its nominal box never reaches: pairs only those instants meet
    assert seen - set(scene.with_obstacles(scene.obstacles_at(0.0)[0]).live_pairs)


def test_a_motion_through_a_base_is_refused():
    raw = _raw({"kind": "circle", "axis": [0, 0, 1], "pivot": [0.1, 0.18, 0.0], "period": 2.0})
    with pytest.raises(SceneError, match=r"obstacle 'bar''s circle motion meets a fixed box of an arm"):
        Scene(parse_scene_spec(raw, "moving.yaml"))
