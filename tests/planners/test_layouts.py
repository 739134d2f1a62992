"""Planning with one layout per query: the learned planner and the planners rebuilt per layout."""

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule

from mammrl.agents.networks import NetworkConfig, make_stochastic_actor
from mammrl.envs import EnvConfig, make_env, make_query_set
from mammrl.planners import PolicyPlanner, validate_paths
from mammrl.planners.layouts import PerLayoutPlanner, layout_groups
from mammrl.planners.prm import PRMPlanner
from mammrl.scene import load_scene
from tests.planners.test_policy import StraightLine

NAME = "dual_arm_layouts"


@pytest.fixture(scope="module")
def scene():
    return load_scene(NAME)


@pytest.fixture(scope="module")
def queries(scene):
    return make_query_set(scene, 40, seed=3, min_distance=EnvConfig.from_file().goal_tolerance, per_layout=5)


def straight(scene, **options):
    cfg = EnvConfig.from_file(noise_std=0.0)
    actor = TensorDictModule(
        StraightLine(cfg.alpha), in_keys=["observation", "desired_goal"], out_keys=["action"]
    )
    return PolicyPlanner(actor, scene, cfg, **options)


def test_each_query_plans_in_its_own_layout(scene, queries):
    """A batch over 8 layouts gives each query the answer of its own fixed scene."""
    res = straight(scene).plan(queries.start, queries.goal, obstacles=queries.obstacles)
    assert 0 < res.success.mean() < 1 and not res.outside.any()
    for i in range(len(queries)):
        fixed = scene.with_obstacles(queries.obstacles[i])
        own = straight(fixed).plan(queries.start[i : i + 1], queries.goal[i : i + 1])
        assert bool(own.success[0]) == bool(res.success[i])
        if res.success[i]:
            np.testing.assert_allclose(res.paths[i], own.paths[0], atol=1e-6)
            assert validate_paths(fixed, [res.paths[i]], 0.01)[0]
    # the queries also valid in the nominal layout, planned there: other answers (the layouts matter)
    ok = (scene.is_valid(queries.start) & scene.is_valid(queries.goal)).numpy()
    assert ok.sum() >= len(ok) // 2
    nominal = straight(scene).plan(queries.start[ok], queries.goal[ok])
    assert nominal.success.tolist() != res.success[ok].tolist()


def test_bad_layouts_are_errors_and_outside_is_flagged(scene, queries):
    planner = straight(scene)
    lay = queries.obstacles.clone()
    lay[7, 0, 8] = 1.2  # the post's yaw beyond pi/4
    with pytest.raises(ValueError, match=r"rows \[7\].*post\.yaw = 1\.2.*allow_outside=True"):
        planner.plan(queries.start, queries.goal, obstacles=lay)
    res = planner.plan(queries.start, queries.goal, obstacles=lay, allow_outside=True)
    assert res.outside.tolist() == [i == 7 for i in range(len(queries))]
    nan = queries.obstacles.clone()
    nan[2, 1, 0] = float("nan")
    with pytest.raises(ValueError, match=r"layout rows \[2\] contain NaN"):
        planner.plan(queries.start, queries.goal, obstacles=nan, allow_outside=True)
    with pytest.raises(ValueError, match=r"one layout or 40 \(one per query\), got 3"):
        planner.plan(queries.start, queries.goal, obstacles=queries.obstacles[:3])
    dual = straight(load_scene("dual_arm"))
    with pytest.raises(ValueError, match="'dual_arm' has no randomised obstacles"):
        dual.plan(queries.start[:1], queries.goal[:1], obstacles=queries.obstacles[:1])


def test_a_goal_in_collision_with_its_layout_names_the_row(scene, queries):
    fixed = scene.with_obstacles(queries.obstacles[4])
    q = scene.sample_uniform(200, torch.Generator().manual_seed(1))
    hits_post = [
        i for i, pairs in enumerate(fixed.colliding_pairs(q)) if pairs and all("post" in p for p in pairs)
    ]
    goal = queries.goal.clone()
    goal[4] = q[hits_post[0]]  # in collision with row 4's post, and nothing else
    with pytest.raises(
        ValueError, match=r"goal rows \[4\] are in collision with their layouts \(row 4: \[\('arm"
    ):
        straight(scene).plan(queries.start, goal, obstacles=queries.obstacles)


@pytest.mark.parametrize("procedure", ["paper", "evaluation"])
def test_a_layout_policy_plans_the_same_paths_in_both_rollouts(scene, queries, procedure):
    """An (untrained) layout-conditioned SAC actor: the fast rollout, which reads the layout
    on plain tensors, equals the TorchRL environment's."""
    torch.manual_seed(0)
    env = make_env(NAME)
    actor = make_stochastic_actor(scene, env.config.alpha, NetworkConfig(), env.action_spec)
    cfg = EnvConfig.from_file(noise_std=0.002)
    options = {"attempts": 1} if procedure == "paper" else {"attempts": 3, "final_approach": True}
    fast = PolicyPlanner(actor, scene, cfg, rollout="fast", **options)
    slow = PolicyPlanner(actor, scene, cfg, rollout="env", **options)
    # near goals, so that some rollouts arrive
    goal = queries.start + 0.15 * (queries.goal - queries.start)
    keep = scene.is_valid(goal, obstacles=queries.obstacles)
    s, g, lay = queries.start[keep], goal[keep], queries.obstacles[keep]
    a = fast.plan(s, g, obstacles=lay)
    b = slow.plan(s, g, obstacles=lay)
    assert a.success.tolist() == b.success.tolist()
    for p, r in zip(a.paths, b.paths, strict=True):
        assert (p is None) == (r is None)
        if p is not None:
            np.testing.assert_allclose(p, r, atol=1e-6)


def test_per_layout_planner_builds_once_per_layout_and_counts_the_build(scene, queries):
    made = []

    def make(fixed):
        made.append(fixed)
        return PRMPlanner(fixed, cache_dir=None, n_samples=400, k=8)

    planner = PerLayoutPlanner(scene, make)
    res = planner.plan(queries.start, queries.goal, obstacles=queries.obstacles)
    groups = layout_groups(queries.obstacles)
    assert len(made) == len(groups) == 8 and [len(r) for _, r in groups] == [5] * 8
    for (layout, rows), (count, build, plan_s) in zip(groups, planner.builds, strict=True):
        assert count == 5 and build > 0
        np.testing.assert_allclose(res.query_time_s[rows], (build + plan_s) / 5)
        fixed = scene.with_obstacles(layout)
        ok = validate_paths(fixed, [res.paths[i] for i in rows], 0.01)
        assert ok.tolist() == res.success[rows].tolist()
    assert res.success.any()
    with pytest.raises(ValueError, match="needs obstacles"):
        planner.plan(queries.start, queries.goal)


def test_workers_give_the_same_answers(scene, queries):
    """Layouts planned in two spawned processes: the same paths as in this one."""
    from functools import partial

    from mammrl.planners import make_prm

    make = partial(make_prm, section={"n_samples": 400, "k": 8, "lazy": True}, cache_dir=None)
    here = PerLayoutPlanner(scene, make).plan(
        queries.start[:10], queries.goal[:10], obstacles=queries.obstacles[:10]
    )
    there = PerLayoutPlanner(scene, make, workers=2).plan(
        queries.start[:10], queries.goal[:10], obstacles=queries.obstacles[:10]
    )
    assert here.success.tolist() == there.success.tolist() and here.success.any()
    for a, b in zip(here.paths, there.paths, strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            np.testing.assert_allclose(a, b)
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        PerLayoutPlanner(scene, make, workers=0)


def train_tiny_layout_run(run):
    """Train a (tiny) run on the layout scene into ``run``; returns ``run``."""
    from mammrl.training.loop import train
    from tests.training.test_train import config

    overrides = ("scene=dual_arm_layouts", "train.max_frames=128", "eval.every_frames=1000000")
    train(config(*overrides, "eval.queries_per_layout=4"), run)
    return run


@pytest.fixture(scope="module")
def tiny_layout_run(tmp_path_factory):
    """A (tiny) trained run on the layout scene, for the plan command."""
    return train_tiny_layout_run(tmp_path_factory.mktemp("layouts") / "run")


def test_plan_command_plans_each_query_in_its_layout(tmp_path, tiny_layout_run, capsys):
    """python -m mammrl.plan: a query file's layouts, --obstacles for --start/--goal, and bad or
    outside layouts as one error line (status 2) unless --allow-outside, which flags them."""
    import json

    from mammrl.plan import main

    scene = load_scene(NAME)
    qs = make_query_set(scene, 4, seed=1, min_distance=EnvConfig.from_file().goal_tolerance, per_layout=2)
    qs.save(tmp_path / "q.npz")
    main([str(tiny_layout_run), "--queries", str(tmp_path / "q.npz"), "--out", str(tmp_path / "p.json")])
    rows = json.loads((tmp_path / "p.json").read_text())["queries"]
    assert [r["obstacles"] for r in rows] == qs.obstacles.tolist() and not any(r["outside"] for r in rows)
    capsys.readouterr()
    start, goal = " ".join(map(str, qs.start[0].tolist())), " ".join(map(str, qs.goal[0].tolist()))
    layout = qs.obstacles[0].clone()
    layout[0, 0] = 0.40  # the post beyond x 0.35
    flat = " ".join(map(str, layout.flatten().tolist()))
    args = [str(tiny_layout_run), "--start", start, "--goal", goal, "--obstacles", flat]
    assert main(args + ["--out", str(tmp_path / "o.json")]) == 2
    assert "post.x = 0.4, expected the declared range [0.15, 0.35]" in capsys.readouterr().err
    main(args + ["--allow-outside", "--out", str(tmp_path / "o.json")])
    assert json.loads((tmp_path / "o.json").read_text())["queries"][0]["outside"] is True
    assert main(args[:-1] + ["1 2 3"]) == 2
    assert "--obstacles must be 18 numbers" in capsys.readouterr().err


def test_planners_of_one_workcell_plan_a_familys_cells_each_in_its_own_scene():
    """RRT-Connect and PRM on the family's template: each cell planned in its own scene (its
    own joints), the paths valid there, from the query's start to its goal, the empty slots'
    joints held still."""
    from mammrl.planners import PRMPlanner
    from mammrl.planners.ompl import OMPLPlanner
    from mammrl.problem.sampling import sample_queries
    from mammrl.scene.cells import load_cell_scene

    template = load_cell_scene("workcells")
    cells = torch.as_tensor(template.sample_layouts(2, seed=7)).float().repeat_interleave(2, 0)
    start, goal = sample_queries(template, 4, torch.Generator().manual_seed(0), 0.1, cells)
    mask = template.joint_mask(cells)
    for planner in (
        OMPLPlanner(template, time_limit=1.0),
        PRMPlanner(template, cache_dir=None, n_samples=300, k=8),
    ):
        result = planner.plan(start, goal, cells)
        assert result.success.any(), type(planner).__name__
        for i, path in enumerate(result.paths):
            if path is None:
                continue
            own = template.cell_scene(cells[i].double())
            pts = torch.as_tensor(path)[:, mask[i]]
            assert own.segment_valid(pts[:-1], pts[1:], 0.01).all()
            np.testing.assert_allclose(path[0], start[i].double().numpy(), atol=1e-6)
            np.testing.assert_allclose(path[-1], goal[i].double().numpy(), atol=1e-6)
            assert np.all(path[:, ~mask[i].numpy()] == start[i].double().numpy()[~mask[i].numpy()])
