"""``python -m mammrl.plan``: inputs and outputs checked before any work, options that do not
apply refused, start = goal timed, and --obstacles for a query file without layouts (issue 23).
The command's main paths are tested in tests/planners/test_policy.py and test_layouts.py."""

import csv
import json
import math

import numpy as np
import pytest
import torch

from mammrl.envs import EnvConfig, QuerySet, make_query_set
from mammrl.scene import load_scene
from mammrl.trajectory import load_trajectory, ros_joint_names
from tests.planners.test_layouts import train_tiny_layout_run
from tests.planners.test_moving import train_tiny_moving_run

HOME = [0.0, -math.pi / 2, math.pi / 2]
Q = " ".join(map(str, HOME + HOME))


@pytest.fixture(scope="module")
def tiny_layout_run(tmp_path_factory):
    return train_tiny_layout_run(tmp_path_factory.mktemp("layouts") / "run")


def _refused(argv, capsys, message):
    """main(argv) is one ``error:`` line holding ``message``, status 2."""
    from mammrl.plan import main

    capsys.readouterr()
    assert main(argv) == 2, argv
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.splitlines()) == 1 and message in err, err


def test_inputs_and_outputs_are_checked_before_planning(tmp_path, tiny_run, capsys, monkeypatch):
    """Item 6: an output that cannot be written is refused before the planner runs (planning
    here would fail the test), and nothing is written, not even the outputs that could be;
    item 10: a --queries directory is named as a directory, not as missing."""
    from mammrl.planners import PolicyPlanner

    QuerySet(torch.tensor([HOME + HOME]), torch.tensor([[0.3] + HOME[1:] + HOME])).save(tmp_path / "q.npz")
    (tmp_path / "file").write_text("")
    before = {p: p.read_bytes() for p in tmp_path.iterdir()}

    def planned(*args, **kwargs):
        raise AssertionError("planned before the paths were checked")

    monkeypatch.setattr(PolicyPlanner, "plan", planned)
    ok, run = str(tmp_path / "ok.json"), str(tiny_run)
    one = [run, "--start", Q, "--goal", Q]
    cases = [
        (
            [*one, "--out", ok, "--trajectory", str(tmp_path / "nodir" / "t.json")],
            f"--trajectory {tmp_path}/nodir/t.json: directory {tmp_path}/nodir does not exist",
        ),
        ([*one, "--trajectory", ok, "--out", str(tmp_path)], f"--out {tmp_path} is a directory"),
        (
            [*one, "--out", ok, "--trajectory-csv", str(tmp_path / "file" / "t.csv")],
            f"--trajectory-csv {tmp_path}/file/t.csv: {tmp_path}/file is not a directory",
        ),
        ([*one, "--out", ok, "--trajectory", ok], f"--out and --trajectory name the same file {ok}"),
        (
            [run, "--queries", str(tmp_path / "q.npz"), "--out", str(tmp_path / "q.npz")],
            f"--out {tmp_path}/q.npz would overwrite --queries",
        ),
        (
            [run, "--queries", str(tmp_path), "--out", ok],
            f"--queries {tmp_path} is a directory; expected a query file (.npz",
        ),
    ]
    for argv, message in cases:
        _refused(argv, capsys, message)
        assert {p: p.read_bytes() for p in tmp_path.iterdir()} == before, argv


def test_options_that_do_not_apply_are_refused(tmp_path, tiny_run, capsys):
    """Item 13: --allow-outside on a scene without randomised obstacles, --per-arm without
    --trajectory (the CSV has no per-arm form): errors that say why, nothing written."""
    one = [str(tiny_run), "--start", Q, "--goal", Q, "--out", str(tmp_path / "p.json")]
    _refused(
        [*one, "--allow-outside"],
        capsys,
        "--allow-outside: scene 'dual_arm' has no randomised obstacles",
    )
    _refused(
        [*one, "--per-arm", "--trajectory-csv", str(tmp_path / "t.csv")],
        capsys,
        "--per-arm splits the --trajectory JSON by arm, and no --trajectory was given",
    )
    assert not list(tmp_path.iterdir())


def test_a_users_planner_shortcuts_its_learned_paths_unless_told_not_to(tiny_run):
    """from_run and the plan command give the user's planner: the fallback on and the learned
    paths shortcut (the evaluation's procedure does neither); each can be turned off
    (tests/planners/test_compiled.py: a shortcut path is valid and never longer)."""
    from mammrl.plan import _parser, _planner
    from mammrl.planners import PolicyPlanner

    user = PolicyPlanner.from_run(tiny_run)
    assert user.shortcut and user.fallback == "rrt_connect"
    assert not PolicyPlanner.from_run(tiny_run, shortcut=False).shortcut
    run = [str(tiny_run), "--start", Q, "--goal", Q]
    assert _planner(_parser().parse_args(run)).shortcut
    assert not _planner(_parser().parse_args([*run, "--no-shortcut"])).shortcut


def test_start_equal_to_goal_is_a_trivial_trajectory(tmp_path, tiny_run):
    """Item 11: solved at cost 0, timed as one sample at rest at t = 0 in the JSON and the
    CSV (which replaces the file that was there), status 0."""
    from mammrl.plan import main

    (tmp_path / "t.csv").write_text("an older file\n")
    files = [str(tmp_path / n) for n in ("p.json", "t.json", "t.csv")]
    argv = [str(tiny_run), "--start", Q, "--goal", Q, "--out", files[0], "--trajectory", files[1]]
    assert main([*argv, "--trajectory-csv", files[2]]) == 0
    (row,) = json.loads((tmp_path / "p.json").read_text())["queries"]
    assert row["success"] and row["cost"] == 0.0
    _, traj = load_trajectory(files[1], 0)
    assert traj.times.tolist() == [0.0] and traj.positions.tolist() == [HOME + HOME]
    assert not traj.velocities.any() and not traj.accelerations.any()
    (line,) = list(csv.DictReader(open(files[2])))
    names = ros_joint_names(load_scene("dual_arm"))
    assert line["query"] == "0" and float(line["time"]) == 0.0
    assert [float(line[f"{n}_pos"]) for n in names] == HOME + HOME
    assert all(float(line[f"{n}_{k}"]) == 0.0 for n in names for k in ("vel", "acc"))


def test_nothing_timed_leaves_an_empty_table_not_a_deleted_file(tmp_path, tiny_run):
    """Item 11: a query that is not solved (its goal is beyond the run's 20 steps of at most
    alpha each, and the fallback is off) has no trajectory: the CSV is its header alone, not
    deleted; status 1."""
    from mammrl.plan import main

    corner = [math.radians(140) - 0.02, math.radians(-45) - 0.02, math.radians(45) + 0.02] * 2
    far = [math.radians(-140) + 0.02, math.radians(-180) + 0.02, math.radians(150) - 0.02] * 2
    (tmp_path / "t.csv").write_text("an older file\n")
    argv = [str(tiny_run), "--start", " ".join(map(str, corner)), "--goal", " ".join(map(str, far))]
    argv += ["--fallback", "none"]
    assert main([*argv, "--out", str(tmp_path / "p.json"), "--trajectory-csv", str(tmp_path / "t.csv")]) == 1
    names = ros_joint_names(load_scene("dual_arm"))
    header = ["query", "time"] + [f"{n}_{k}" for k in ("pos", "vel", "acc") for n in names]
    assert list(csv.reader(open(tmp_path / "t.csv"))) == [header]


def test_obstacles_apply_to_every_query_of_a_file_without_layouts(tmp_path, tiny_layout_run, capsys):
    """Item 12: a query file without an 'obstacles' array plans every query in the --obstacles
    layout (the same paths as the planner given that layout) and is checked in it: a start
    free in the nominal layout but in collision in that one is refused, naming the file. A
    file with layouts and --obstacles, or neither on a layout scene, is refused."""
    from mammrl.plan import main
    from mammrl.planners import PolicyPlanner

    scene = load_scene("dual_arm_layouts")
    qs = make_query_set(scene, 4, seed=1, min_distance=EnvConfig.from_file().goal_tolerance, per_layout=2)
    layout = qs.obstacles[0]
    flat = " ".join(map(str, layout.flatten().tolist()))
    QuerySet(qs.start[:2], qs.goal[:2]).save(tmp_path / "bare.npz")
    qs.save(tmp_path / "layouts.npz")
    run, out = str(tiny_layout_run), str(tmp_path / "p.json")
    direct = PolicyPlanner.from_run(tiny_layout_run).plan(qs.start[:2], qs.goal[:2], obstacles=layout)
    status = main([run, "--queries", str(tmp_path / "bare.npz"), "--obstacles", flat, "--out", out])
    assert status == (0 if direct.success.all() else 1)  # planned, not refused (2)
    rows = json.loads((tmp_path / "p.json").read_text())["queries"]
    assert [r["obstacles"] for r in rows] == [layout.tolist()] * 2 and not any(r["outside"] for r in rows)
    assert [r["success"] for r in rows] == direct.success.tolist()
    for r, p in zip(rows, direct.paths, strict=True):
        assert (r["path"] is None) == (p is None) and (p is None or np.allclose(r["path"], p))

    # a start that is free nominally and in collision in the layout: checked in the layout
    nominal, there = (scene.with_obstacles(x) for x in (scene.layouts.nominal, layout.numpy()))
    g = torch.Generator().manual_seed(0)
    q = scene.joint_low + (scene.joint_high - scene.joint_low) * torch.rand(2000, 6, generator=g)
    blocked = q[nominal.is_valid(q) & ~there.is_valid(q)]
    assert len(blocked)
    QuerySet(blocked[:1], qs.goal[:1]).save(tmp_path / "blocked.npz")
    assert there.is_valid(qs.goal[:1]).all()
    _refused(
        [run, "--queries", str(tmp_path / "blocked.npz"), "--obstacles", flat],
        capsys,
        f"query file {tmp_path}/blocked.npz: start rows [0] are in collision",
    )
    _refused(
        [run, "--queries", str(tmp_path / "layouts.npz"), "--obstacles", flat],
        capsys,
        f"--obstacles: the query file {tmp_path}/layouts.npz gives each query's layout already",
    )
    _refused(
        [run, "--queries", str(tmp_path / "bare.npz")],
        capsys,
        f"query file {tmp_path}/bare.npz has no 'obstacles' array, and scene 'dual_arm_layouts' "
        "plans each query in a layout: give one per query in the file, or one for all with --obstacles",
    )


def test_the_fallback_answers_what_the_policy_cannot_and_says_so(tmp_path, tiny_run, capsys):
    """Issue 25: by default a query no learned rollout solves goes to RRT-Connect, and each
    query's ``planner`` says who answered; ``--fallback none`` plans with the policy alone."""
    pytest.importorskip("ompl")
    from mammrl.plan import main

    scene = load_scene("dual_arm")
    make_query_set(scene, 3, seed=5, min_distance=EnvConfig.from_file().goal_tolerance).save(
        tmp_path / "q.npz"
    )
    base = [str(tiny_run), "--queries", str(tmp_path / "q.npz"), "--out"]
    alone, both = tmp_path / "alone.json", tmp_path / "both.json"
    main([*base, str(alone), "--fallback", "none"])
    assert main([*base, str(both)]) == 0  # every query answered
    rows_alone = json.loads(alone.read_text())["queries"]
    rows = json.loads(both.read_text())["queries"]
    assert all(r["success"] and r["planner"] in ("learned", "rrt_connect") for r in rows)
    for a, b in zip(rows_alone, rows, strict=True):
        assert a["planner"] == ("learned" if a["success"] else "")
        if a["success"]:
            assert b["planner"] == "learned" and b["path"] == a["path"]
        else:
            assert b["planner"] == "rrt_connect" and a["path"] is None
    _refused([*base, str(both), "--fallback", "rrt"], capsys, "fallback must be None (off) or one of")
    _refused(
        [*base, str(both), "--fallback-time-limit", "0"], capsys, "fallback_time_limit must be a positive"
    )


@pytest.fixture(scope="module")
def tiny_moving_run(tmp_path_factory):
    """A (tiny) trained run on the moving bar's scene, for the plan command."""
    return train_tiny_moving_run(tmp_path_factory.mktemp("moving") / "run")


def test_plan_command_plans_among_moving_obstacles(tmp_path, tiny_moving_run, capsys):
    """A moving run plans timed: each query's times and phase in the JSON (a query file's
    phases, or --phase), the trajectories on the plans' own clocks; --phase of the wrong length,
    --phase with a query file and a fallback are refused, one error line each."""
    from mammrl.plan import main

    scene = load_scene("dual_arm_moving")
    qs = make_query_set(scene, 3, seed=2, min_distance=EnvConfig.from_file().goal_tolerance)
    qs.save(tmp_path / "q.npz")
    out, traj, run = tmp_path / "p.json", tmp_path / "t.json", str(tiny_moving_run)
    main([run, "--queries", str(tmp_path / "q.npz"), "--out", str(out), "--trajectory", str(traj)])
    rows = json.loads(out.read_text())["queries"]
    assert [r["phase"] for r in rows] == qs.phase.tolist()
    timed = json.loads(traj.read_text())
    assert timed["method"] == "timed"
    for row, t in zip(rows, timed["trajectories"], strict=True):
        assert (row["path"] is None) == (row["times"] is None) == (t["joint_trajectory"] is None)
        if row["path"] is not None:
            assert len(row["times"]) == len(row["path"]) and row["times"][0] == 0.0
            assert t["method"] == "timed" and t["duration_s"] == pytest.approx(row["times"][-1])
    start, goal = (" ".join(map(str, x[0].tolist())) for x in (qs.start, qs.goal))
    capsys.readouterr()
    main([run, "--start", start, "--goal", goal, "--phase", "1.5"])
    (row,) = json.loads(capsys.readouterr().out)["queries"]
    assert row["phase"] == [1.5]
    one = [run, "--start", start, "--goal", goal]
    _refused([*one, "--phase", "1 2"], capsys, "--phase must be 1 numbers (one per layout row ['bar']")
    _refused(
        [run, "--queries", str(tmp_path / "q.npz"), "--phase", "1"],
        capsys,
        "gives each query's phases already",
    )
    _refused([*one, "--fallback", "rrt_connect"], capsys, "has moving obstacles, and a fallback plans")
    _refused(
        [*one, "--no-shortcut"], capsys, "has moving obstacles, and its timed plans are the policy's own"
    )


def test_a_run_of_the_arm_network_plans_a_scene_file_it_never_saw(tmp_path, tiny_run, capsys):
    """Issue 26: ``--scene`` plans another cell with the run's weights (the arm network with box
    tokens: any number of arms and boxes); every answer is a valid path of that cell, and
    weights that do not fit a scene are one error line."""
    import yaml

    from mammrl.agents.checkpoint import build_algorithm, checkpoint_path, load_checkpoint, save_checkpoint
    from mammrl.plan import main
    from mammrl.scene import parse_scene_spec, sample_workcells

    pytest.importorskip("ompl")
    cfg = load_checkpoint(checkpoint_path(tiny_run))["config"]
    net = {"arch": "arms", "arm_embed": 16, "attention_heads": 2, "obstacle_tokens": True}
    arms_cfg = {**cfg, "network": {**cfg["network"], **net}}
    torch.manual_seed(0)
    save_checkpoint(tmp_path / "arms.pt", arms_cfg, build_algorithm(arms_cfg, "cpu")[0].state_dict(), {}, {})
    cell = next(c for c in sample_workcells(20, seed=2) if len(c["arms"]) == 3 and len(c["obstacles"]) > 2)
    (tmp_path / "cell.yaml").write_text(yaml.safe_dump(cell))
    scene = load_scene(parse_scene_spec(cell), dtype=torch.float64)
    tol = EnvConfig.from_file().goal_tolerance
    make_query_set(scene, 3, seed=1, min_distance=tol).save(tmp_path / "q.npz")
    argv = [
        str(tmp_path / "arms.pt"),
        "--scene",
        str(tmp_path / "cell.yaml"),
        "--queries",
        str(tmp_path / "q.npz"),
    ]
    assert main([*argv, "--out", str(tmp_path / "out.json")]) == 0  # the fallback answers the rest
    out = json.loads((tmp_path / "out.json").read_text())
    assert out["scene"] == cell["name"] and len(out["queries"]) == 3
    for row in out["queries"]:
        path = torch.tensor(row["path"], dtype=torch.float64)
        assert path.shape[1] == 9 and torch.equal(path[0], torch.tensor(row["start"], dtype=torch.float64))
        assert float((path[-1] - torch.tensor(row["goal"], dtype=torch.float64)).norm()) <= tol + 1e-6
        assert scene.is_valid(path).all()
    _refused(
        [*argv, "--scene", "dual_ur5e"],
        capsys,
        "are for arms of 3 joints (omx3); scene 'dual_ur5e' has arms of other joint counts: "
        "left (ur5e, 6), right (ur5e, 6)",
    )


def test_a_familys_run_refuses_a_scene_outside_the_family_or_plans_it_flagged(tmp_path, tiny_run, capsys):
    """Issue 26: weights trained on the workcell family plan a member (a shipped cell) as they
    are; a scene outside the family is one error line naming what is out of range, or, with
    --allow-outside, planned and flagged with those lines."""
    import yaml

    from mammrl.agents.checkpoint import (
        CheckpointError,
        build_algorithm,
        checkpoint_path,
        load_checkpoint,
        save_checkpoint,
    )
    from mammrl.plan import main
    from mammrl.planners import PolicyPlanner
    from mammrl.scene import WorkcellError, load_cell_scene, load_scene_config

    cfg = load_checkpoint(checkpoint_path(tiny_run))["config"]
    net = {"arch": "arms", "arm_embed": 16, "attention_heads": 2, "obstacle_tokens": True}
    family_cfg = {**cfg, "scene": load_scene_config("workcells"), "network": {**cfg["network"], **net}}
    torch.manual_seed(0)
    run = tmp_path / "family.pt"
    save_checkpoint(run, family_cfg, build_algorithm(family_cfg, "cpu")[0].state_dict(), {}, {})
    member = PolicyPlanner.from_run(
        run, scene=load_scene_config("triple_arm"), fallback=None, allow_outside=True
    )
    assert member.outside_family == [] and member.scene.dof == 9
    # the kernel computes the box tokens of a fixed cell: a member plans compiled
    assert member._compiled_policy() is not None
    qs = make_query_set(member.scene, 6, seed=4, min_distance=EnvConfig.from_file().goal_tolerance)
    want = member.plan(qs.start, qs.goal)
    # the scene as its name, its built Scene (load_scene(path)) or its spec: the same planner
    for given in ("triple_arm", load_scene("triple_arm"), load_scene("triple_arm").spec):
        got = PolicyPlanner.from_run(run, scene=given, fallback=None).plan(qs.start, qs.goal)
        assert got.success.tolist() == want.success.tolist()
        assert all(
            a is None and b is None or np.array_equal(a, b)
            for a, b in zip(got.paths, want.paths, strict=True)
        )
    with pytest.raises(TypeError, match=r"scene=3: expected a scene config, a scene's name or \.yaml path"):
        PolicyPlanner.from_run(run, scene=3)
    # the family itself (its name, file or built template) is the run's own template; its
    # nominal cell given as a plain scene is that one cell; a run of one cell refuses the family
    for given in ("workcells", load_cell_scene("workcells")):
        assert PolicyPlanner.from_run(run, scene=given, fallback=None).scene.cells is not None
    nominal = {k: v for k, v in load_scene_config("workcells").items() if k != "cell"}
    one = PolicyPlanner.from_run(run, scene=nominal, fallback=None)
    assert one.scene.cells is None and one._compiled_policy() is not None
    with pytest.raises(
        CheckpointError, match=r"scene 'workcells' is the family 'workcells', and the weights"
    ):
        PolicyPlanner.from_run(tiny_run, scene="workcells")
    wide = load_scene_config("dual_arm")
    wide["name"], wide["arms"][1]["pos"] = "dual_arm_wide", [0.0, 0.6, 0.0]
    (tmp_path / "wide.yaml").write_text(yaml.safe_dump(wide))
    scene = load_scene(tmp_path / "wide.yaml")
    make_query_set(scene, 2, seed=1, min_distance=EnvConfig.from_file().goal_tolerance).save(
        tmp_path / "q.npz"
    )
    argv = [str(run), "--scene", str(tmp_path / "wide.yaml"), "--queries", str(tmp_path / "q.npz")]
    capsys.readouterr()
    with pytest.raises(WorkcellError, match="scene 'dual_arm_wide' is not a cell of the family 'workcells'"):
        PolicyPlanner.from_run(run, scene=scene)  # a built Scene is checked as its file is
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: scene 'dual_arm_wide' is not a cell of the family 'workcells'"), err
    assert (
        "spacing 0.6000 m outside [0.25, 0.4]" in err and "--allow-outside" in err and "Traceback" not in err
    )
    main([*argv, "--allow-outside", "--fallback", "none", "--out", str(tmp_path / "out.json")])
    out = json.loads((tmp_path / "out.json").read_text())
    assert any("spacing 0.6000 m outside [0.25, 0.4]" in line for line in out["outside_family"])
    assert len(out["queries"]) == 2
