"""Query sets: seeded generation, the .npz format, validation, disjointness from training."""

import zipfile

import numpy as np
import pytest
import torch

from mammrl.envs import QuerySet, make_env, make_query_set
from mammrl.scene import load_scene

TOL = 0.2 * 0.3813


@pytest.fixture(scope="module")
def scene():
    return load_scene("dual_arm")


def test_query_set_is_seeded_and_valid(scene):
    a, b = (
        make_query_set(scene, 300, seed=4, min_distance=TOL),
        make_query_set(scene, 300, seed=4, min_distance=TOL),
    )
    assert torch.equal(a.start, b.start) and torch.equal(a.goal, b.goal)
    assert not torch.equal(a.start, make_query_set(scene, 300, seed=5, min_distance=TOL).start)
    assert scene.is_valid(a.start).all() and scene.is_valid(a.goal).all()
    assert (torch.linalg.vector_norm(a.goal - a.start, dim=-1) > TOL).all()


def test_evaluation_set_is_disjoint_from_training_draws(scene):
    """Same seed: the evaluation stream shares no configuration with the training resets."""
    queries = make_query_set(scene, 500, seed=0, min_distance=TOL)
    env = make_env(scene, num_envs=5000, seed=0)
    drawn = torch.cat([env.reset()[k] for k in ("observation", "desired_goal")] * 1)
    evals = torch.cat([queries.start, queries.goal])
    nearest = torch.cdist(evals.double(), drawn.double()).min(dim=1).values
    assert nearest.min() > 1e-3


def test_validation_set_is_its_own_stream_and_layouts(scene):
    """Training's held-out set (validation=True) is seeded, valid, and shares no query or
    layout with the evaluation's set of the same seed, which its best checkpoint never saw."""
    val = make_query_set(scene, 300, seed=0, min_distance=TOL, validation=True)
    again = make_query_set(scene, 300, seed=0, min_distance=TOL, validation=True)
    test = make_query_set(scene, 300, seed=0, min_distance=TOL)
    assert torch.equal(val.start, again.start) and torch.equal(val.goal, again.goal)
    assert scene.is_valid(val.start).all() and scene.is_valid(val.goal).all()
    nearest = torch.cdist(torch.cat([val.start, val.goal]), torch.cat([test.start, test.goal])).min(dim=1)
    assert nearest.values.min() > 1e-3
    layouts = load_scene("dual_arm_layouts")
    a, b = (make_query_set(layouts, 40, 0, TOL, per_layout=10, validation=v) for v in (True, False))
    rows = a.obstacles[::10].flatten(1)
    assert torch.cdist(rows, b.obstacles[::10].flatten(1)).min() > 1e-3


def test_save_load_round_trip(tmp_path, scene):
    qs = make_query_set(scene, 50, seed=1, min_distance=TOL)
    path = qs.save(tmp_path / "sub" / "queries.npz")
    with np.load(path) as data:
        assert sorted(data.files) == ["goal", "scene", "seed", "start"]
        assert data["start"].shape == (50, 6) and data["start"].dtype == np.float64
    back = QuerySet.load(path, scene)
    assert torch.equal(back.start, qs.start.double()) and torch.equal(back.goal, qs.goal.double())
    assert back.seed == 1 and back.scene == "dual_arm" and len(back) == 50
    assert not list(tmp_path.glob("sub/*.tmp*"))


def test_env_resets_to_a_query_file(tmp_path, scene):
    qs = make_query_set(scene, 16, seed=2, min_distance=TOL)
    env = make_env(scene, num_envs=16)
    loaded = QuerySet.load(qs.save(tmp_path / "q.npz"), env.scene, env.goal_tolerance)
    td = env.reset_to(loaded.start, loaded.goal)
    torch.testing.assert_close(td["observation"], qs.start)
    torch.testing.assert_close(td["desired_goal"], qs.goal)


def _write(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    "arrays,message",
    [
        (
            {"start": np.zeros((3, 6))},
            r"missing array\(s\) \['goal'\]; expected arrays 'start' and 'goal' of shape \(B, 6\)",
        ),
        (
            {"begin": np.zeros((3, 6)), "goal": np.zeros((3, 6))},
            r"missing array\(s\) \['start'\].*found \['begin', 'goal'\]",
        ),
        (
            {"start": np.zeros((3, 5)), "goal": np.zeros((3, 5))},
            r"'start' must have shape \(B, 6\), got \(3, 5\)",
        ),
        ({"start": np.zeros(6), "goal": np.zeros(6)}, r"'start' must have shape \(B, 6\), got \(6,\)"),
        ({"start": np.zeros((3, 6)), "goal": np.zeros((2, 6))}, r"start and goal must have the same shape"),
        (
            {"start": np.zeros((2, 6)), "goal": np.zeros((2, 6))},
            r"start rows \[0, 1\] are outside the joint limits",
        ),
    ],
)
def test_bad_query_files(tmp_path, scene, arrays, message):
    with pytest.raises(ValueError, match=message):
        QuerySet.load(_write(tmp_path / "bad.npz", **arrays), scene)


def test_query_file_with_colliding_or_trivial_rows(tmp_path, scene):
    qs = make_query_set(scene, 4, seed=3, min_distance=TOL)
    start = qs.start.double().numpy().copy()
    start[2] = [0.624, -np.pi / 2, np.pi / 2, 0.0, -np.pi / 2, np.pi / 2]  # arm 1's gripper in the bar
    with pytest.raises(
        ValueError, match=r"start rows \[2\] are in collision \(row 2: \[\('arm1/gripper', 'bar'\)\]\)"
    ):
        QuerySet.load(_write(tmp_path / "c.npz", start=start, goal=qs.goal.double().numpy()), scene)
    goal = qs.start.double().numpy().copy()
    with pytest.raises(ValueError, match=r"goal rows \[0, 1, 2, 3\] are within"):
        QuerySet.load(_write(tmp_path / "t.npz", start=qs.start.double().numpy(), goal=goal), scene, TOL)


def test_unreadable_and_missing_query_files(tmp_path, scene):
    """A text file, a bare .npy or a broken archive is named as not an .npz, with what it
    should hold (numpy alone would call a text file pickled data)."""
    text = tmp_path / "queries.txt"
    text.write_text("0.1 -1.2 1.4 0.2 -1.8 2.0\n")
    npy = tmp_path / "start.npy"
    np.save(npy, np.zeros((2, 6)))
    expected = r"; expected arrays 'start' and 'goal' of shape \(B, 6\)"
    for path in (text, npy):
        with pytest.raises(ValueError, match=rf"query file {path} is not an .npz archive{expected}") as e:
            QuerySet.load(path, scene)
        assert "pickle" not in str(e.value)
    broken = tmp_path / "broken.npz"
    with zipfile.ZipFile(broken, "w") as z:
        z.writestr("start.npy", b"\x93NUMPY garbage")  # an .npy magic, then no valid header
    with pytest.raises(ValueError, match=rf"query file {broken}: not a readable .npz archive .*{expected}"):
        QuerySet.load(broken, scene)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        QuerySet.load(tmp_path / "none.npz", scene)


def test_a_query_file_keeps_its_float64_numbers(tmp_path, scene):
    """The file's float64 starts and goals come back bit for bit (not rounded to the scene's
    float32), so a plan from a query file starts and ends exactly where the file says."""
    from mammrl.envs import EnvConfig
    from mammrl.planners import PolicyPlanner
    from tests.planners.test_policy import planner

    qs = make_query_set(scene, 4, seed=7, min_distance=TOL)
    start = qs.start.double().numpy() + 1.234567891e-8  # off every float32
    goal = qs.goal.double().numpy() - 9.87654321e-9
    assert not np.array_equal(start.astype(np.float32).astype(np.float64), start)
    back = QuerySet.load(_write(tmp_path / "q.npz", start=start, goal=goal), scene)
    assert back.start.dtype == torch.float64
    np.testing.assert_array_equal(back.start.numpy(), start)
    np.testing.assert_array_equal(back.goal.numpy(), goal)
    p = planner(scene)
    assert (
        isinstance(p, PolicyPlanner) and p.env_config.noise_std == EnvConfig.from_file(noise_std=0).noise_std
    )
    result = p.plan(back.start, back.goal)
    for i, path in enumerate(result.paths):
        if path is not None:
            np.testing.assert_array_equal(path[0], start[i])
            np.testing.assert_array_equal(path[-1], goal[i])
    assert result.success.any()


def test_an_empty_query_file_or_a_directory_is_a_clear_error(tmp_path, scene):
    with pytest.raises(
        ValueError, match=r"no queries \(start and goal of shape \(0, 6\)\); expected at least one"
    ):
        QuerySet.load(_write(tmp_path / "e.npz", start=np.zeros((0, 6)), goal=np.zeros((0, 6))), scene)
    with pytest.raises(ValueError, match="is a directory; expected an .npz file"):
        QuerySet.load(tmp_path, scene)
