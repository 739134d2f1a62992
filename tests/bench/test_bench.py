"""The benchmark command runs and prints its table (tiny settings; speed targets are not tested)."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from mammrl.bench import collision
from mammrl.bench import main as bench_main


def _scripted_times(monkeypatch, module, times):
    """``module.median_time`` returns ``times`` in call order (each timed function still runs
    once), so every figure of the table follows by hand."""
    queue = list(times)

    def fake(fn, repeats, device, min_time=0.05):
        fn()
        return queue.pop(0)

    monkeypatch.setattr(module, "median_time", fake)
    return queue


@pytest.mark.parametrize("t_torch_64,verdict", [(2e-3, "meets"), (4e-3, "MISSES")])
def test_collision_benchmark_prints_table(capsys, monkeypatch, t_torch_64, verdict):
    # batch 1: torch 1 ms, MuJoCo 10 ms; batch 64: torch t_torch_64, MuJoCo 10 ms; segments 0.1 s
    left = _scripted_times(monkeypatch, collision, [1e-3, 1e-2, t_torch_64, 1e-2, 0.1])
    figures = collision.run("dual_arm", batches=(1, 64), repeats=1, segments=8)
    out = capsys.readouterr().out
    assert not left
    assert "machine: Linux" in out and "command: python -m mammrl.bench" in out
    assert figures["torch@1"] == pytest.approx(1000) and figures["mujoco@1"] == pytest.approx(100)
    assert figures["torch@64"] == pytest.approx(64 / t_torch_64) and figures["mujoco@64"] == pytest.approx(
        6400
    )
    assert figures["segments/s"] == pytest.approx(80)
    assert "| torch (cpu) | 1 | 1,000 | 10.00 |" in out
    ratio = 64 / t_torch_64 / 6400
    assert f"| torch (cpu) | 64 | {64 / t_torch_64:,.0f} | {ratio:.2f} |" in out
    assert f"torch / MuJoCo at batch 64: {ratio:.2f}x ({verdict} the target of 5x)" in out


def test_a_row_that_does_not_fit_the_header_is_an_error():
    from mammrl.bench.common import print_table

    with pytest.raises(ValueError, match=r"table row \['sac'\] has 3 cells for 2 columns"):
        print_table("t", torch.device("cpu"), ["algo", "success"], [["sac", "0.9", "extra"]])


def test_unknown_benchmark():
    from mammrl.bench import BENCHMARKS

    names = ",".join(BENCHMARKS)
    with pytest.raises(
        ValueError, match=rf"unknown command 'nope'; usage: python -m mammrl.bench \{{{names}\}}"
    ):
        bench_main(["nope"])


def test_bench_usage_lines_name_the_real_command(capsys):
    """``python -m mammrl.bench`` is the documented command (the README, the tables' command
    line): its usage and every benchmark's --help say so."""
    assert bench_main(["--help"]) == 0
    assert capsys.readouterr().out.startswith("usage: python -m mammrl.bench {collision,")
    with pytest.raises(SystemExit):
        bench_main(["layouts", "--help"])
    assert capsys.readouterr().out.startswith("usage: python -m mammrl.bench layouts [-h]")


def test_a_missing_run_is_an_error_line_and_status_2(tmp_path):
    """python -m mammrl.bench reports bad input like every command: no traceback, status 2."""
    proc = subprocess.run(
        [sys.executable, "-m", "mammrl.bench", "planner", "--run", str(tmp_path / "none")],
        capture_output=True,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("error: ") and str(tmp_path / "none") in proc.stderr
    assert "Traceback" not in proc.stderr


def test_env_benchmark_prints_table(capsys, monkeypatch):
    from mammrl.bench import env

    # dm_control 1 ms a step; torch 1 ms for N=1 and 0.2 ms for N=8: 1,000 and 40,000 steps/s
    left = _scripted_times(monkeypatch, env, [1e-3, 1e-3, 2e-4])
    figures = env.run("dual_arm", sizes=(1, 8), repeats=1)
    out = capsys.readouterr().out
    assert not left
    assert figures["dm_control@1"] == pytest.approx(1000) and figures["torch@8"] == pytest.approx(40_000)
    assert "| dm_control (MuJoCo checks) | 1 | 1,000 | 1.0 |" in out
    assert "| torch (cpu) | 8 | 40,000 | 40.0 |" in out
    verdict = "torch at N=8: 40,000 steps/s (MISSES the target of 100,000), 40x dm_control"
    assert f"{verdict} (MISSES the target of 100x)" in out


def test_learning_report_of_a_finished_run(tmp_path, capsys):
    from mammrl.bench import learning
    from mammrl.training.loop import train
    from tests.training.test_train import config

    train(config("eval.attempts=2", "train.max_frames=256"), tmp_path / "sac")
    figures = learning.report([tmp_path / "sac"], "tiny")
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("| sac |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    header = next(line for line in out.splitlines() if line.startswith("| algo |"))
    assert len(cells) == len(header.strip("|").split("|")) == 11
    assert cells[1].endswith("(2)")  # success with the run's 2 attempts
    assert cells[7] == "not reached" or " s / " in cells[7]
    assert figures[0]["curve"] and figures[0]["deterministic"]
    assert figures[0]["single_s"] > 0 and figures[0]["batched_s"] > 0
    assert "held-out success against wall time and frames" in out


def test_prm_benchmark_prints_table(capsys):
    from mammrl.bench import prm
    from mammrl.envs import EnvConfig, make_query_set
    from mammrl.planners import PRMPlanner
    from mammrl.scene import load_scene

    figures = prm.run("dual_arm", n_samples=120, k=4, queries=12)
    out = capsys.readouterr().out
    assert "| roadmap build | 120 samples, k=4 |" in out and "query, batched" in out
    # the same roadmap and queries, planned here one by one: the success the table must show
    scene = load_scene("dual_arm")
    qs = make_query_set(scene, 12, seed=0, min_distance=EnvConfig.from_file().goal_tolerance)
    planner = PRMPlanner(scene, cache_dir=None, n_samples=120, k=4)
    solved = [bool(planner.plan(qs.start[i : i + 1], qs.goal[i : i + 1]).success[0]) for i in range(12)]
    assert figures["success"] == sum(solved) / 12
    assert f"success {sum(solved) / 12:.2f}" in out and figures["build_s"] > 0


def test_planner_benchmark_ablates_the_procedure(tmp_path, capsys):
    from mammrl.bench import planner
    from mammrl.training.loop import train
    from tests.training.test_train import config

    run = tmp_path / "run"
    train(config("train.max_frames=128", "eval.every_frames=1000000"), run)
    summary = planner.run(str(run), queries=4, n_samples=600, cache_dir=str(tmp_path / "cache"))
    out = capsys.readouterr().out
    assert list(summary) == [*planner.VARIANTS, "prm", "reference"]
    for name in summary:
        assert f"| {name} |" in out
    assert summary["prm"]["success"] == summary["reference"]["success"] == 1.0
    assert "| prm | 1.000 |" in out


def test_scaling_benchmark_reads_an_evaluation(tmp_path, capsys):
    import json

    from hydra import compose, initialize_config_dir

    from mammrl.bench import scaling
    from mammrl.evaluate import run_evaluation
    from mammrl.paths import conf_dir
    from mammrl.scene import load_scene
    from mammrl.training.logger import read_metric
    from mammrl.training.loop import train
    from tests.training.test_train import _mixed_queries, config

    run = tmp_path / "sac"
    train(config("train.max_frames=256", "eval.attempts=1"), run)
    queries = _mixed_queries(tmp_path / "mixed.npz")  # 8 the final approach solves: both solve some
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[f"runs.sac={run}", f"queries.file={queries}", "queries.batched=true"]
            + ["prm.n_samples=400", "reference.n_samples=400", "logger.backend=none"]
            + [f"cache_dir={tmp_path / 'cache'}"],
        )
    run_evaluation(cfg, tmp_path / "eval")
    (r,) = scaling.run([tmp_path / "eval"])
    out = capsys.readouterr().out
    assert "| dual_arm | 6 | 2 |" in out and "dual_arm: success" in out
    ours = json.loads((tmp_path / "eval" / "planner_sac.json").read_text())["queries"]
    ref = json.loads((tmp_path / "eval" / "planner_reference.json").read_text())["queries"]
    both = [(a["cost"], b["cost"]) for a, b in zip(ours, ref, strict=True) if a["success"] and b["success"]]
    assert len(both) >= 8
    assert r["cost_ratio"] == pytest.approx(np.mean([a / b for a, b in both]))
    # the blocked fraction against dense sampling of each straight line (not segment_valid):
    # at least the lines dense sampling finds blocked, at most those and the ones passing
    # within 2 mm of contact (MuJoCo's distance), where the certified check may refuse
    from mammrl.scene.reference import MujocoChecker

    scene = load_scene("dual_arm", dtype=torch.float64)
    s, g = torch.tensor([q["start"] for q in ref]), torch.tensor([q["goal"] for q in ref])
    t = torch.linspace(0, 1, 2001, dtype=torch.float64)[:, None, None]
    points = s + t * (g - s)
    dense = ~scene.is_valid(points.reshape(-1, 6)).reshape(2001, -1).all(0).numpy()
    clearance = MujocoChecker(scene.spec).min_distance(points[::10].reshape(-1, 6)).reshape(201, -1).min(0)
    near = dense | (clearance < 2e-3)
    assert dense.mean() <= r["blocked"] <= near.mean()
    assert r["prm_samples"] == 400 and r["prm_k"] == 10 and r["prm_build_s"] > 0
    assert r["success_paper"] == read_metric(run, "eval/success_rate_deterministic")[-1]["value"]


def test_trajectory_benchmark_times_every_planner_both_ways(tmp_path, capsys, tiny_run):
    """Rows per planner and method; the figures match retime() on the same planner's paths
    (their count, and the segments' execution time, computed here again)."""
    import numpy as np

    from mammrl.bench import trajectory
    from mammrl.envs import EnvConfig, make_query_set
    from mammrl.planners import make_prm
    from mammrl.scene import load_scene
    from mammrl.trajectory import METHODS, retime

    fig = tmp_path / "traj.png"
    out = trajectory.run(
        run_dir=str(tiny_run), queries=6, n_samples=600, cache_dir=str(tmp_path / "cache"), figure=str(fig)
    )
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = capsys.readouterr().out
    planners = ("learned", "learned+shortcut", "learned+fallback", "prm", "reference")
    assert set(out) == {(p, m) for p in planners for m in METHODS}
    for (name, method), row in out.items():
        assert f"| {name} | {method} | {row['paths']} |" in text
        assert sum(row[k] for k in trajectory.VIOLATIONS) == 0
    scene = load_scene("dual_arm")
    qs = make_query_set(scene, 6, 0, EnvConfig.from_file().goal_tolerance)
    res = make_prm(scene, {"n_samples": 600}, tmp_path / "cache").plan(qs.start, qs.goal)
    paths = [p for p in res.paths if p is not None]
    assert out["prm", "segments"]["paths"] == len(paths)
    durations = [retime(scene, p, method="segments").duration for p in paths]
    assert out["prm", "segments"]["execution_s"] == pytest.approx(np.mean(durations))
    out = trajectory.run(run_dir=str(tiny_run), queries=3, roadmaps=False)
    assert {name for name, _ in out} == {"learned", "learned+shortcut", "learned+fallback"}
    with pytest.raises(SystemExit):
        trajectory.main(["--no-roadmaps"])
    assert "--no-roadmaps leaves no planner without --run" in capsys.readouterr().err


def test_latency_benchmark_times_every_planner(tmp_path, capsys, monkeypatch, tiny_run):
    """Every planner's row; the medians and p95s are those of the per-query times that the
    one-at-a-time loop measured (the environment rollouts and the reference on fewer)."""
    import numpy as np

    from mammrl.bench import latency

    measured = []
    real = latency.plan_one_at_a_time

    def spy(planner, start, goal, *rest):
        out = real(planner, start, goal, *rest)
        measured.append(np.array(out[2]) * 1e3)
        return out

    monkeypatch.setattr(latency, "plan_one_at_a_time", spy)
    figures = latency.run(
        str(tiny_run), queries=4, single=3, baseline_single=2, n_samples=600,
        cache_dir=str(tmp_path / "cache"), ompl_time_limit=0.05,
    )  # fmt: skip
    out = capsys.readouterr().out
    rows = ["learned", "learned, raw", "learned, paper", "learned, fast", "learned, env"]
    rows += ["prm", "reference", "ompl rrt_connect", "ompl bit_star"]
    for name in rows:
        assert f"| {name} |" in out and np.isfinite(figures[name]["median_ms"])
    looped = [name for name in figures if name in rows and not name.startswith("ompl")]
    assert len(looped) == len(measured) == 7
    for name, times in zip(looped, measured, strict=True):
        assert len(times) == (2 if name.endswith(", env") or name == "reference" else 3), name
        assert figures[name]["median_ms"] == pytest.approx(np.median(times))
        assert figures[name]["p95_ms"] == pytest.approx(np.percentile(times, 95))
        assert f"| {np.median(times):.2f} | {np.percentile(times, 95):.2f} | {len(times)} |" in out
    assert figures["prm"]["success"] == 1.0 and figures["ompl rrt_connect"]["batched_ms"] is None
    assert figures["checker_us"]["compiled (numba)"] > 0
    assert "validate a reference path at 0.01 rad, certified" in out
    assert "- one query, median <= 1.5 ms:" in out and "- median <= 1/3 of RRT-Connect's:" in out
    assert "- compiled = env rollout: success within 0.2 points:" in out


@pytest.mark.parametrize("has_reference", [False, True])
def test_scaling_targets_line_without_a_cost_against_the_reference(capsys, monkeypatch, has_reference):
    """An evaluation without the reference (or with no query both solved) has no cost ratio:
    the line says so and checks the success target alone, with no 'nan'."""
    import math

    from mammrl.bench import scaling

    row = {
        "scene": "triple_arm", "dof": 9, "arms": 3, "blocked": 0.4, "t95": math.nan, "t99": math.nan,
        "success": 0.995, "success_paper": 0.9, "cost_ratio": math.nan, "has_reference": has_reference,
        "plan_ms": 2.0, "prm_samples": 400, "prm_k": 10, "prm_build_s": 1.0, "prm_ms": 3.0,
        "prm_success": 1.0, "ref_ms": math.nan, "queries": 6,
    }  # fmt: skip
    monkeypatch.setattr(scaling, "row", lambda d, learned="sac": dict(row))
    scaling.run([Path("eval")])
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("triple_arm: success"))
    why = (
        "no query solved by both it and the reference" if has_reference else "no reference in the evaluation"
    )
    assert line.startswith("triple_arm: success 0.995 (target >= 0.99), cost against the reference: - (")
    assert why in line and "meets the success target; the cost target (<= 1.05) is not checked" in line
    assert "nan" not in out
    row["success"] = 0.5
    scaling.run([Path("eval")])
    assert "MISSES the success target" in capsys.readouterr().out
