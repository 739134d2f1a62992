"""The learned planner's rollout and validation, driven by a scripted straight-line actor."""

import csv
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule
from torch import nn

from mammrl.envs import EnvConfig, make_query_set
from mammrl.planners import PolicyPlanner, path_cost, validate_paths
from mammrl.scene import load_scene

HOME = [0.0, -math.pi / 2, math.pi / 2]


class StraightLine(nn.Module):
    """Heads straight for the goal: a = (goal - q) / alpha (the env projects onto the ball)."""

    def __init__(self, alpha):
        super().__init__()
        self.alpha = alpha

    def forward(self, q, goal):
        return (goal - q) / self.alpha


class NoisyStraight(nn.Module):
    """A stochastic policy whose mean heads straight for the goal, with a fixed spread."""

    def __init__(self, scale):
        super().__init__()
        self.scale = scale

    def forward(self, q, goal):
        loc = torch.atanh(((goal - q) / 0.3813).clamp(-0.999, 0.999))
        return loc, torch.full_like(loc, self.scale)


def noisy_straight_actor(scale):
    from torchrl.modules import ProbabilisticActor, TanhNormal

    module = TensorDictModule(
        NoisyStraight(scale), in_keys=["observation", "desired_goal"], out_keys=["loc", "scale"]
    )
    return ProbabilisticActor(module, in_keys=["loc", "scale"], distribution_class=TanhNormal)


def planner(scene, **env):
    cfg = EnvConfig.from_file(**{"noise_std": 0.0, **env})
    actor = TensorDictModule(
        StraightLine(cfg.alpha), in_keys=["observation", "desired_goal"], out_keys=["action"]
    )
    return PolicyPlanner(actor, scene, cfg)


@pytest.fixture(scope="module")
def scene():
    return load_scene("dual_arm")


def test_free_straight_lines_are_planned_exactly(scene):
    qs = make_query_set(scene, 64, seed=0, min_distance=0.0763)
    free = scene.segment_valid(qs.start, qs.goal, 0.01)
    result = planner(scene).plan(qs.start, qs.goal)
    assert free.sum() > 30
    for i in torch.nonzero(free).flatten().tolist():
        assert result.success[i], result.reason[i]
        path = result.paths[i]
        np.testing.assert_array_equal(path[0], qs.start[i].double().numpy())
        np.testing.assert_array_equal(path[-1], qs.goal[i].double().numpy())
        straight = float(torch.linalg.vector_norm(qs.goal[i].double() - qs.start[i].double()))
        assert result.cost[i] == pytest.approx(straight, rel=1e-5)
        assert result.cost[i] == pytest.approx(path_cost(path))
    assert np.all(np.isinf(result.cost[~result.success]))
    assert all(result.paths[i] is None and result.reason[i] for i in np.nonzero(~result.success)[0])


def test_blocked_straight_line_fails_and_is_not_returned(scene):
    start = [-0.5] + HOME[1:] + HOME
    goal = [1.6] + HOME[1:] + HOME  # arm 1's gripper sweeps through the bar
    result = planner(scene).plan([start], [goal])
    assert not result.success[0] and result.paths[0] is None
    assert "not reached" in result.reason[0]


def test_a_path_that_skips_over_the_bar_fails_validation(scene):
    """One big step checked only at its end point lets the env jump the bar; the planner's
    fine validation of every segment catches it and reports a failure."""
    start = [-0.5] + HOME[1:] + HOME
    goal = [1.6] + HOME[1:] + HOME
    result = planner(scene, alpha=2.2, substeps=1).plan([start], [goal])
    assert not result.success[0] and result.paths[0] is None
    assert "failed validation" in result.reason[0]
    assert not validate_paths(scene, [np.array([start, goal])], 0.01)[0]


def test_trivial_query_is_the_straight_segment(scene):
    start = torch.tensor(HOME + HOME)
    goal = start + 0.01
    result = planner(scene).plan(start, goal)
    assert result.success[0] and len(result.paths[0]) == 2
    assert result.cost[0] == pytest.approx(0.01 * math.sqrt(6), rel=1e-4)


def test_query_in_collision_or_outside_limits_is_an_error(scene):
    bar = [math.atan2(0.18, 0.25)] + HOME[1:] + HOME
    with pytest.raises(ValueError, match=r"plan: start rows \[0\] are in collision"):
        planner(scene).plan([bar], [HOME + HOME])
    with pytest.raises(ValueError, match=r"plan: goal rows \[0\] are outside the joint limits"):
        planner(scene).plan([HOME + HOME], [[0.0, 0.0, 0.0] + HOME])
    with pytest.raises(ValueError, match=r"plan: start must have shape \(B, 6\) or \(6,\)"):
        planner(scene).plan([[0.0] * 5], [HOME + HOME])


def test_plan_command_writes_json(tmp_path, tiny_run):
    """python -m mammrl.plan on a (tiny) trained run, with a query file and --out."""
    from mammrl.plan import main

    qs = make_query_set(load_scene("dual_arm"), 3, seed=1, min_distance=0.0763)
    qs.save(tmp_path / "q.npz")
    code = main([str(tiny_run), "--queries", str(tmp_path / "q.npz"), "--out", str(tmp_path / "p.json")])
    out = json.loads((tmp_path / "p.json").read_text())
    assert len(out["queries"]) == 3 and code == (0 if all(r["success"] for r in out["queries"]) else 1)
    for row, s in zip(out["queries"], qs.start, strict=True):
        np.testing.assert_allclose(row["start"], s.double().numpy())
        assert (row["path"] is None) == (not row["success"]) == (row["cost"] is None)
        if row["success"]:
            np.testing.assert_allclose(row["path"][0], row["start"])
            np.testing.assert_allclose(row["path"][-1], row["goal"])
    with pytest.raises(SystemExit) as e:
        main([str(tiny_run), "--start", "0 0 0"])  # no goal: argparse's usage error
    assert e.value.code == 2


def test_plan_command_exit_status_says_whether_every_query_was_solved(tmp_path, tiny_run):
    """0 when all are solved (goals 0.1 rad away and visible: the final approach's one step),
    1 when one is not: a goal 8.0 rad away, beyond 20 steps (the run's max_steps) of at most
    alpha each, whatever the policy does (the fallback off: RRT-Connect would answer it)."""
    from mammrl.envs import QuerySet
    from mammrl.plan import main

    scene = load_scene("dual_arm")
    near_s = torch.tensor([[-0.5] + HOME[1:] + HOME, [-1.0] + HOME[1:] + [0.3] + HOME[1:]])
    near_g = near_s + torch.tensor([0.1, 0, 0, 0, 0, 0])
    corner = torch.tensor([math.radians(140) - 0.02, math.radians(-45) - 0.02, math.radians(45) + 0.02] * 2)
    opposite = torch.tensor(
        [math.radians(-140) + 0.02, math.radians(-180) + 0.02, math.radians(150) - 0.02] * 2
    )
    assert float(torch.linalg.vector_norm(opposite - corner)) > 20 * 0.3813 + 0.0763
    for name, start, goal, status in [
        ("near", near_s, near_g, 0),
        ("far", torch.cat([near_s, corner[None]]), torch.cat([near_g, opposite[None]]), 1),
    ]:
        assert scene.is_valid(torch.cat([start, goal])).all()
        QuerySet(start, goal).save(tmp_path / f"{name}.npz")
        out = tmp_path / f"{name}.json"
        argv = [str(tiny_run), "--queries", str(tmp_path / f"{name}.npz"), "--out", str(out)]
        assert main([*argv, "--fallback", "none"]) == status
        rows = json.loads(out.read_text())["queries"]
        assert [r["success"] for r in rows] == [True, True] + [False] * (len(rows) - 2)
        assert rows[0]["cost"] == pytest.approx(0.1, abs=1e-6)


def test_plan_command_writes_timed_trajectories(tmp_path, tiny_run):
    """--trajectory: the ROS JointTrajectory of every solved query is retime() of its path,
    null for the unsolved one (the fallback off); --per-arm splits the same samples by arm;
    --trajectory-csv holds the same numbers."""
    from mammrl.envs import QuerySet
    from mammrl.plan import main
    from mammrl.trajectory import load_trajectory, retime

    scene = load_scene("dual_arm")
    start = torch.tensor([[-0.5] + HOME[1:] + HOME, [-1.0] + HOME[1:] + [0.3] + HOME[1:]])
    corner = torch.tensor([math.radians(140) - 0.02, math.radians(-45) - 0.02, math.radians(45) + 0.02] * 2)
    far = torch.tensor([math.radians(-140) + 0.02, math.radians(-180) + 0.02, math.radians(150) - 0.02] * 2)
    goal = torch.cat([start + torch.tensor([0.1, 0, 0, 0, 0, 0]), far[None]])
    QuerySet(torch.cat([start, corner[None]]), goal).save(tmp_path / "q.npz")
    files = {k: tmp_path / f"{k}.json" for k in ("paths", "virtual", "arms")}
    base = [str(tiny_run), "--queries", str(tmp_path / "q.npz"), "--out", str(files["paths"])]
    base += ["--fallback", "none"]
    assert (
        main([*base, "--trajectory", str(files["virtual"]), "--trajectory-csv", str(tmp_path / "t.csv")]) == 1
    )
    assert main([*base, "--trajectory", str(files["arms"]), "--per-arm", "--dt", "0.02"]) == 1
    paths = [r["path"] for r in json.loads(files["paths"].read_text())["queries"]]
    virtual, arms = (json.loads(files[k].read_text()) for k in ("virtual", "arms"))
    assert virtual["layout"] == "virtual_arm" and arms["layout"] == "per_arm" and arms["dt"] == 0.02
    assert virtual["trajectories"][2]["joint_trajectory"] is None and paths[2] is None
    for i in (0, 1):
        expected = retime(scene, np.array(paths[i]))
        _, got = load_trajectory(files["virtual"], i)
        np.testing.assert_allclose(got.positions, expected.positions)
        np.testing.assert_allclose(got.times, expected.times, atol=1e-9)
        _, split = load_trajectory(files["arms"], i)
        np.testing.assert_allclose(split.positions, retime(scene, np.array(paths[i]), dt=0.02).positions)
        assert list(arms["trajectories"][i]["joint_trajectories"]) == ["arm1", "arm2"]
    rows = list(csv.DictReader(open(tmp_path / "t.csv")))
    assert {r["query"] for r in rows} == {"0", "1"}
    assert float(rows[-1]["arm1_joint1_pos"]) == pytest.approx(paths[1][-1][0])
    with pytest.raises(ValueError, match=r"query 2 has no trajectory \(no path\)"):
        load_trajectory(files["virtual"], 2)
    broken = json.loads(files["virtual"].read_text())
    del broken["trajectories"][0]["joint_trajectory"]["points"][3]["velocities"]
    (tmp_path / "broken.json").write_text(json.dumps(broken))
    with pytest.raises(ValueError, match="broken.json is malformed"):
        load_trajectory(tmp_path / "broken.json", 0)


def test_a_path_that_cannot_be_timed_is_null_with_its_reason(tmp_path, tiny_run, monkeypatch):
    """The paths' JSON is written first; the untimed query's trajectory is null with the
    reason, the others are there, and the exit status is 1."""
    import mammrl.trajectory as trajectory
    from mammrl.envs import QuerySet
    from mammrl.plan import main

    start = torch.tensor([[-0.5] + HOME[1:] + HOME, [-1.0] + HOME[1:] + [0.3] + HOME[1:]])
    QuerySet(start, start + torch.tensor([0.1, 0, 0, 0, 0, 0])).save(tmp_path / "q.npz")
    real = trajectory.retime

    def refuse_the_second(scene, path, **kw):
        if path[0][0] == -1.0:
            raise trajectory.TrajectoryError("the path is not collision-free (scripted)")
        return real(scene, path, **kw)

    monkeypatch.setattr(trajectory, "retime", refuse_the_second)
    out, traj = tmp_path / "p.json", tmp_path / "t.json"
    assert (
        main(
            [
                str(tiny_run),
                "--queries",
                str(tmp_path / "q.npz"),
                "--out",
                str(out),
                "--trajectory",
                str(traj),
            ]
        )
        == 1
    )
    assert all(r["success"] for r in json.loads(out.read_text())["queries"])
    rows = json.loads(traj.read_text())["trajectories"]
    assert rows[0]["joint_trajectory"] is not None and rows[0]["method"] == "spline"
    assert (
        rows[1]["joint_trajectory"] is None
        and rows[1]["reason"] == "the path is not collision-free (scripted)"
    )
    assert main([str(tiny_run), "--queries", str(tmp_path / "q.npz"), "--dt", "0"]) == 2  # before planning


def _q(q):
    return " ".join(map(str, q))


BAR = [math.atan2(0.18, 0.25)] + HOME[1:] + HOME  # arm1's gripper in the bar
GOAL = [0.5] + HOME[1:] + HOME


@pytest.mark.parametrize(
    "start,goal,message",
    [
        ([math.nan] + HOME[1:] + HOME, GOAL, r"plan: start contains NaN or inf \(rows \[0\], first: \[nan,"),
        (HOME, GOAL, r"plan: start must have shape \(B, 6\) or \(6,\), got \(3,\)"),
        (BAR, GOAL, r"plan: start rows \[0\] are in collision \(row 0: \[\('arm1/gripper', 'bar'\)\]\)"),
        (HOME + HOME, [0.0, 0.0, 0.0] + HOME, r"plan: goal rows \[0\] are outside the joint limits"),
    ],
)
def test_plan_command_reports_bad_queries(tiny_run, capsys, start, goal, message):
    """One ``error:`` line naming the bad value, status 2 (not 1: that means "not solved")."""
    from mammrl.plan import main

    assert main([str(tiny_run), "--start", _q(start), "--goal", _q(goal)]) == 2
    err = capsys.readouterr().err
    assert re.match("error: " + message, err), err
    assert len(err.splitlines()) == 1 and "Traceback" not in err


def test_plan_command_reports_a_bad_run_or_query_file(tmp_path, tiny_run, capsys):
    from mammrl.plan import main

    text = tmp_path / "queries.txt"
    text.write_text("0 -1.57 1.57 0 -1.57 1.57\n")
    corrupted = tmp_path / "bad.pt"
    corrupted.write_bytes((tiny_run / "checkpoints" / "last.pt").read_bytes()[:100])
    one = ["--start", _q(HOME + HOME), "--goal", _q(GOAL)]
    cases = [
        ([str(tmp_path / "none"), *one], f"'{tmp_path / 'none'}'"),
        ([str(corrupted), *one], f"checkpoint {corrupted} is corrupted"),
        (
            [str(tiny_run), "--queries", str(text)],
            f"query file {text} is not an .npz archive; expected arrays",
        ),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("error: ") and message in err and "Traceback" not in err, err


def test_plan_command_exits_2_in_a_process(tmp_path):
    """The module run as a script: status 2 and one error line, no traceback."""
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mammrl.plan",
            str(tmp_path / "none"),
            "--start",
            _q(HOME + HOME),
            "--goal",
            _q(HOME + HOME),
        ],
        capture_output=True,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        timeout=300,
    )
    assert proc.returncode == 2 and proc.stderr.startswith("error: ") and "Traceback" not in proc.stderr
    assert str(tmp_path / "none") in proc.stderr


def test_attempts_keep_the_shortest_valid_path(scene):
    """With a stochastic actor, more attempts can only keep or shorten each successful path."""
    actor = noisy_straight_actor(0.3)
    qs = make_query_set(scene, 32, seed=4, min_distance=0.0763)
    cfg = EnvConfig.from_file(noise_std=0.0)
    one = PolicyPlanner(actor, scene, cfg).plan(qs.start, qs.goal)
    many = PolicyPlanner(actor, scene, cfg, attempts=4).plan(qs.start, qs.goal)
    assert many.success.sum() >= one.success.sum()
    both = one.success & many.success
    assert np.all(many.cost[both] <= one.cost[both] + 1e-9)
    assert validate_paths(scene, [p for p in many.paths if p is not None], 0.01).all()
    with pytest.raises(ValueError, match="attempts must be an integer >= 1, got 0"):
        PolicyPlanner(actor, scene, cfg, attempts=0)


def test_shortcut_option_never_lengthens_a_path(scene):
    start = [-1.2] + HOME[1:] + HOME
    goal = [-0.3] + HOME[1:] + [0.4] + HOME[1:]
    plain = planner(scene).plan([start], [goal])
    short_planner = planner(scene)
    short_planner.shortcut = True
    short = short_planner.plan([start], [goal])
    assert plain.success[0] and short.success[0]
    assert short.cost[0] <= plain.cost[0] + 1e-9 and len(short.paths[0]) <= len(plain.paths[0])
    assert validate_paths(scene, short.paths, 0.01)[0]


class FullStep(nn.Module):
    """Always a full step of alpha straight at the goal: near the goal it overshoots."""

    def forward(self, q, goal):
        d = goal - q
        return d / torch.linalg.vector_norm(d, dim=-1, keepdim=True).clamp(min=1e-12)


def full_step_planner(scene, **kw):
    actor = TensorDictModule(FullStep(), in_keys=["observation", "desired_goal"], out_keys=["action"])
    return PolicyPlanner(actor, scene, EnvConfig.from_file(noise_std=0.0), **kw)


def test_final_approach_lands_on_the_goal(scene):
    """Full alpha steps reach the goal ball only when the remainder d mod alpha falls within
    eta * alpha of 0 or alpha; with the final approach every free query ends on the goal and
    costs exactly the straight distance."""
    qs = make_query_set(scene, 64, seed=2, min_distance=0.0763)
    free = scene.segment_valid(qs.start, qs.goal, 0.01).numpy()
    cfg = EnvConfig.from_file()
    d = torch.linalg.vector_norm(qs.goal.double() - qs.start.double(), dim=-1).numpy()
    rem = np.mod(d, cfg.alpha)
    circles = free & (rem > cfg.goal_tolerance) & (rem < cfg.alpha - cfg.goal_tolerance)
    assert circles.sum() >= 5
    plain = full_step_planner(scene).plan(qs.start, qs.goal)
    assert not plain.success[circles].any()
    snap = full_step_planner(scene, final_approach=True).plan(qs.start, qs.goal)
    assert snap.success[free].all()
    np.testing.assert_allclose(snap.cost[free], d[free], rtol=1e-5)
    for i in np.nonzero(free)[0]:
        # k full steps, then the goal: no measured point inside the goal ball is kept
        assert len(snap.paths[i]) == int(np.ceil(d[i] / cfg.alpha)) + 1


def test_exact_moves_refuse_a_move_that_jumps_the_bar(scene):
    """The move that skips over the bar (checked only at its end) is refused during the
    rollout with exact_moves: a failure to reach the goal, not a path failing validation."""
    start = [-0.5] + HOME[1:] + HOME
    goal = [1.6] + HOME[1:] + HOME
    p = planner(scene, alpha=2.2, substeps=1)
    p.exact_moves = True
    result = p.plan([start], [goal])
    assert not result.success[0] and "not reached" in result.reason[0]
    assert p._env(1).config.exact_check_step == p.validate_step


def test_sampling_only_while_stuck(scene, monkeypatch):
    """Rollouts that may sample follow the mean while it makes progress (identical paths on
    free queries, though a sample is drawn at every step) and sample once a move is refused
    (the blocked straight line). A sample of NaN shows where one is used: the environment
    refuses a NaN action."""
    qs = make_query_set(scene, 64, seed=0, min_distance=0.0763)
    free = scene.segment_valid(qs.start, qs.goal, 0.01)
    s, g = qs.start[free][:8], qs.goal[free][:8]
    p = planner(scene)
    mean_paths = p._rollout(s, g, sample=False)
    sampled = p._rollout(s, g, sample=True)
    for a, b in zip(mean_paths, sampled, strict=True):
        np.testing.assert_array_equal(a, b)
    p.sampling = "always"
    always = p._rollout(s, g, sample=True)
    differ = [
        b is None or a.shape != b.shape or not np.allclose(a, b)
        for a, b in zip(mean_paths, always, strict=True)
    ]
    assert any(differ)
    p.sampling = "stuck"
    monkeypatch.setattr(
        PolicyPlanner, "_sample", lambda self, obs, mean, eps: torch.full_like(mean, float("nan"))
    )
    for a, b in zip(mean_paths, p._rollout(s, g, sample=True), strict=True):
        np.testing.assert_array_equal(a, b)  # drawn, never used
    blocked = torch.tensor([[-0.5] + HOME[1:] + HOME]), torch.tensor([[1.6] + HOME[1:] + HOME])
    assert p._rollout(*blocked, sample=False) == [None]
    with pytest.raises(ValueError, match="action contains NaN"):
        p._rollout(*blocked, sample=True)  # stuck at the bar: the sample is used


class AwayFromGoal(nn.Module):
    """Backs away from the goal by 0.05 alpha a step: never closer, never refused."""

    def __init__(self):
        super().__init__()
        self.calls = 0

    def forward(self, q, goal):
        self.calls += 1
        d = goal - q
        return -0.05 * d / torch.linalg.vector_norm(d, dim=-1, keepdim=True)


@pytest.mark.parametrize("patience", [1, 3, 5])
def test_patience_steps_without_progress_start_the_sampling(scene, monkeypatch, patience):
    """No move brings the rollout closer: after ``patience`` such steps it samples, so the
    first sample used comes with actor call patience + 1 (a NaN sample shows where: the
    environment refuses it)."""
    away = AwayFromGoal()
    actor = TensorDictModule(away, in_keys=["observation", "desired_goal"], out_keys=["action"])
    p = PolicyPlanner(actor, scene, EnvConfig.from_file(noise_std=0.0), patience=patience)
    monkeypatch.setattr(
        PolicyPlanner, "_sample", lambda self, obs, mean, eps: torch.full_like(mean, float("nan"))
    )
    s, g = torch.tensor([[-0.5] + HOME[1:] + HOME]), torch.tensor([[-1.5] + HOME[1:] + HOME])
    with pytest.raises(ValueError, match="action contains NaN"):
        p._rollout(s, g, sample=True)
    assert away.calls == patience + 1


def test_action_noise_replaces_the_policys_own_samples(scene):
    """A stochastic actor samples its own distribution unless action_noise is set: then, like a
    deterministic actor, the mean plus Gaussian noise of that std, clipped to the box."""
    from tensordict import TensorDict

    cfg = EnvConfig.from_file(noise_std=0.0)
    n = 4000
    obs = TensorDict({"observation": torch.zeros(n, 6), "desired_goal": torch.full((n, 6), 0.1)}, [n])
    mean = torch.full((n, 6), 0.1 / 0.3813).tanh()
    eps = torch.randn(n, 6, generator=torch.Generator().manual_seed(0))
    own = PolicyPlanner(noisy_straight_actor(1e-3), scene, cfg)._sample(obs.clone(), mean, eps)
    assert (own - mean).abs().max() < 0.01  # its own, nearly deterministic, distribution
    for actor in (noisy_straight_actor(1e-3), planner(scene).actor):
        sampled = PolicyPlanner(actor, scene, cfg, action_noise=0.1)._sample(obs.clone(), mean, eps)
        assert (sampled - mean).std().item() == pytest.approx(0.1, rel=0.05)  # 7 std from the box
        wide = PolicyPlanner(actor, scene, cfg, action_noise=5.0)._sample(obs.clone(), mean, eps)
        assert wide.abs().max() <= 1 and (wide.abs() == 1).float().mean() > 0.5  # clipped
    default = PolicyPlanner(planner(scene).actor, scene, cfg)._sample(obs.clone(), mean, eps)
    assert (default - mean).std().item() == pytest.approx(0.2, rel=0.1)  # TD3's exploration noise


def test_sampled_plans_are_reproducible_and_leave_the_global_rng_alone(scene):
    actor = noisy_straight_actor(0.5)
    qs = make_query_set(scene, 16, seed=5, min_distance=0.0763)
    p = PolicyPlanner(actor, scene, EnvConfig.from_file(), attempts=3, sampling="always")
    state = torch.get_rng_state()
    first, second = p.plan(qs.start, qs.goal), p.plan(qs.start, qs.goal)
    assert torch.equal(state, torch.get_rng_state())
    np.testing.assert_array_equal(first.success, second.success)
    for a, b in zip(first.paths, second.paths, strict=True):
        assert (a is None and b is None) or np.array_equal(a, b)


def test_planner_options_are_checked_and_restored(scene):
    p = planner(scene)
    assert p.follows_paper
    with p.configured(attempts=3, final_approach=True):
        assert p.attempts == 3 and p.final_approach and not p.follows_paper
    assert p.attempts == 1 and not p.final_approach and p.follows_paper
    with p.configured(sampling="always"):  # acts only on extra attempts: still the paper's
        assert p.follows_paper
    with pytest.raises(ValueError, match=r"unknown planner options \['attempt'\]"):
        with p.configured(attempt=2):
            pass
    actor = p.actor
    cfg = EnvConfig.from_file()
    with pytest.raises(ValueError, match="sampling must be one of .*, got 'often'"):
        PolicyPlanner(actor, scene, cfg, sampling="often")
    with pytest.raises(ValueError, match=r"patience must be an integer >= 1 \(steps\), got 0"):
        PolicyPlanner(actor, scene, cfg, patience=0)
    with pytest.raises(ValueError, match="action_noise must be null or a positive number, got -0.1"):
        PolicyPlanner(actor, scene, cfg, action_noise=-0.1)


def test_training_evaluation_adds_the_paper_procedure_only_when_it_differs(scene):
    from mammrl.training.loop import evaluate

    qs = make_query_set(scene, 8, seed=3, min_distance=0.0763)
    p = planner(scene)
    assert set(evaluate(p, qs)) == {"eval/success_rate", "eval/path_cost", "eval/time_s"}
    p.final_approach = True
    metrics = evaluate(p, qs)
    assert {"eval/success_rate_deterministic", "eval/path_cost_deterministic"} <= set(metrics)
    assert p.final_approach  # restored after the paper-procedure pass


class StraightParam(nn.Module):
    """TD3-like: a pre-tanh output whose tanh heads straight for the goal."""

    def forward(self, q, goal):
        return torch.atanh(((goal - q) / 0.3813).clamp(-0.999, 0.999))


def straight_td3_actor():
    from tensordict.nn import TensorDictSequential
    from torchrl.data import Bounded
    from torchrl.modules import TanhModule

    body = TensorDictModule(StraightParam(), in_keys=["observation", "desired_goal"], out_keys=["param"])
    spec = Bounded(low=-1.0, high=1.0, shape=(6,))
    return TensorDictSequential(body, TanhModule(in_keys=["param"], out_keys=["action"], spec=spec))


@pytest.mark.parametrize("kind", ["sac", "td3"])
def test_plain_policy_gives_the_actors_deterministic_action(scene, kind):
    """The fast rollout's actor call: the same numbers as the TorchRL actor, saturated ones too."""
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from mammrl.agents.networks import NetworkConfig, make_deterministic_actor, make_stochastic_actor
    from mammrl.envs import MAMEnv
    from mammrl.planners.policy import _PlainPolicy

    make = make_stochastic_actor if kind == "sac" else make_deterministic_actor
    actor = make(scene, 0.3813, NetworkConfig(), MAMEnv(scene, 1).action_spec)
    with torch.no_grad():
        for p in actor.parameters():
            p.mul_(20.0)  # drive many outputs into tanh's flat ends
    plain = _PlainPolicy(actor)
    assert plain.kind == kind
    g = torch.Generator().manual_seed(3)
    q, goal = scene.sample_uniform(64, g), scene.sample_uniform(64, g)
    td = TensorDict({"observation": q, "achieved_goal": q, "desired_goal": goal}, batch_size=[64])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        expected = actor(td)["action"]
        got = plain.mean(q, goal)[0]
    assert torch.equal(got, expected) and (expected.abs() > 0.999).any()


@pytest.mark.parametrize("noise_std", [0.0, 0.002])
@pytest.mark.parametrize("actor", ["sac", "td3", "mlp"])
@pytest.mark.parametrize("procedure", ["paper", "evaluation"])
def test_fast_rollout_plans_the_env_rollouts_paths(scene, noise_std, actor, procedure):
    """The plain-tensor rollout and the TorchRL environment's give the same paths: the same
    moves refused, the same noise, the same samples while stuck (``mlp``: SAC's network,
    sampling its own distribution)."""
    cfg = EnvConfig.from_file(noise_std=noise_std)
    actors = {"sac": lambda: noisy_straight_actor(0.5), "td3": straight_td3_actor}
    module = straight_mlp_actor(scene) if actor == "mlp" else actors[actor]()
    options = (
        {"attempts": 1}
        if procedure == "paper"
        else {"attempts": 4, "final_approach": True, "exact_moves": True}
    )
    if actor != "mlp" and procedure != "paper":
        options["action_noise"] = 0.3
    qs = make_query_set(scene, 40, seed=5, min_distance=cfg.goal_tolerance)
    fast = PolicyPlanner(module, scene, cfg, rollout="fast", **options).plan(qs.start, qs.goal)
    env = PolicyPlanner(module, scene, cfg, rollout="env", **options).plan(qs.start, qs.goal)
    assert fast.success.tolist() == env.success.tolist()
    assert 0 < fast.success.mean() < 1  # the bar blocks some straight lines
    for a, b in zip(fast.paths, env.paths, strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            assert a.shape == b.shape and np.allclose(a, b, atol=1e-6)


def straight_mlp_actor(scene, seed=0):
    """SAC's actor (an MLP) with weights that head for the goal, loc ~ (goal - q) / alpha
    through ReLU pairs, plus small random weights everywhere: every output is a full dot
    product, as a trained network's is, so that its numbers depend on how BLAS sums them."""
    from mammrl.agents.networks import NetworkConfig, make_stochastic_actor
    from mammrl.envs import MAMEnv

    actor = make_stochastic_actor(scene, 0.3813, NetworkConfig(), MAMEnv(scene, 1).action_spec)
    return straight_weights(actor, scene.dof, seed, scale_bias=-1.0)


def straight_weights(actor, d, seed=0, scale_bias=None):
    """``actor``'s three Linear layers set to head for the goal through ReLU pairs (output
    j ~ (goal - q)_j / alpha), plus small random weights everywhere; ``scale_bias``: the bias
    of a SAC head's scale half, None for an actor without one (TD3's)."""
    linear = [m for m in actor.modules() if isinstance(m, nn.Linear)]
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in linear:
            m.weight.copy_(0.02 * torch.randn(m.weight.shape, generator=g) / m.weight.shape[1] ** 0.5)
            m.bias.zero_()
        eye = torch.eye(d)
        first, second, last = linear
        first.weight[:d, 2 * d : 3 * d] += eye  # + delta, then - delta ("delta" is the third feature)
        first.weight[d : 2 * d, 2 * d : 3 * d] -= eye
        second.weight[: 2 * d, : 2 * d] += torch.eye(2 * d)
        last.weight[:d, :d] += eye
        last.weight[:d, d : 2 * d] -= eye
        if scale_bias is not None:
            last.bias[d:] = scale_bias  # the scale's pre-activation
    return actor


def test_a_query_gets_the_same_answer_alone_in_any_batch_and_order(scene):
    """Each query draws its noise and samples from its own stream and the network computes
    every row in fixed blocks: planned alone, in a batch, in another batch or reversed, a
    query gets the same path, bit for bit, and the same success (the evaluation's procedure,
    transition noise on, an MLP whose outputs are full dot products)."""
    cfg = EnvConfig.from_file()
    options = {"attempts": 4, "final_approach": True, "exact_moves": True, "action_noise": 0.5}
    p = PolicyPlanner(straight_mlp_actor(scene), scene, cfg, **options)
    qs = make_query_set(scene, 21, seed=11, min_distance=cfg.goal_tolerance)
    batch = p.plan(qs.start, qs.goal)
    assert 0 < batch.success.mean() < 1  # the bar blocks some, sampling saves some
    order = np.arange(21)[::-1].copy()
    reversed_ = p.plan(qs.start[order], qs.goal[order])
    other = make_query_set(scene, 13, seed=12, min_distance=cfg.goal_tolerance)
    mixed = p.plan(torch.cat([other.start, qs.start[:5]]), torch.cat([other.goal, qs.goal[:5]]))
    answers = {
        "reversed": [(j, reversed_, k) for k, j in enumerate(order)],
        "mixed": [(j, mixed, 13 + j) for j in range(5)],
        "alone": [(j, p.plan(qs.start[j], qs.goal[j]), 0) for j in range(0, 21, 4)],
    }
    for name, rows in answers.items():
        for j, result, k in rows:
            assert result.success[k] == batch.success[j], (name, j)
            a, b = result.paths[k], batch.paths[j]
            assert (a is None and b is None) or np.array_equal(a, b), (name, j)


def test_blocked_rows_do_not_depend_on_the_batch_size(scene):
    """The network's rows computed in blocks give the same numbers for any number of rows
    (unblocked BLAS sums rows of batches of other sizes in other orders)."""
    from mammrl.planners.policy import _PlainPolicy

    plain = _PlainPolicy(straight_mlp_actor(scene, seed=1))
    g = torch.Generator().manual_seed(0)
    q, goal = scene.sample_uniform(200, g), scene.sample_uniform(200, g)
    full = plain.mean(q, goal)[0]
    for n in (1, 3, 7, 9, 50):
        for i in (0, 17, 150):
            assert torch.equal(plain.mean(q[i : i + n], goal[i : i + n])[0], full[i : i + n]), (n, i)


@pytest.mark.parametrize(
    ("noise_std", "actor", "procedure"),
    [
        (0.0, "sac", "paper"),
        (0.002, "mlp", "paper"),
        (0.0, "mlp", "evaluation"),
        (0.002, "sac", "evaluation"),
    ],
)
def test_fast_rollout_plans_the_env_rollouts_paths_on_three_arms(noise_std, actor, procedure):
    """The same oracle on three arms (9-D): the plain-tensor rollout, stepping
    ``mammrl.envs.transition``, and the TorchRL environment's give the same paths, with and
    without noise, by the points alone (the paper's procedure) and with exact moves (the
    certified segment alone against the points and the segment)."""
    test_fast_rollout_plans_the_env_rollouts_paths(load_scene("triple_arm"), noise_std, actor, procedure)
