"""The benchmark command runs and prints its table (tiny settings; speed targets are not tested)."""

import os
import re
import subprocess
import sys

import numpy as np
import pytest
import torch

from mammrl.bench import collision
from mammrl.bench import main as bench_main


def test_collision_benchmark_prints_table(capsys):
    figures = collision.run("dual_arm", batches=(1, 64), repeats=1, segments=8)
    out = capsys.readouterr().out
    assert "machine: Linux" in out and "command: python -m mammrl.bench" in out
    rows = [line for line in out.splitlines() if line.startswith("| torch") or line.startswith("| mujoco")]
    assert len(rows) == 4
    assert re.search(r"torch / MuJoCo at batch 64: [\d.]+x", out)
    assert "segment_valid" in out
    assert figures["torch@64"] > 0 and figures["mujoco@64"] > 0
    assert figures["ratio"] == pytest.approx(figures["torch@64"] / figures["mujoco@64"])


def test_a_row_that_does_not_fit_the_header_is_an_error():
    from mammrl.bench.common import print_table

    with pytest.raises(ValueError, match=r"table row \['sac'\] has 3 cells for 2 columns"):
        print_table("t", torch.device("cpu"), ["algo", "success"], [["sac", "0.9", "extra"]])


def test_unknown_benchmark():
    from mammrl.bench import BENCHMARKS

    names = ",".join(BENCHMARKS)
    with pytest.raises(ValueError, match=rf"unknown command 'nope'; usage: mammrl bench \{{{names}\}}"):
        bench_main(["nope"])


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


def test_env_benchmark_prints_table(capsys):
    from mammrl.bench import env

    figures = env.run("dual_arm", sizes=(1, 8), repeats=1)
    out = capsys.readouterr().out
    assert "| dm_control (MuJoCo checks) | 1 |" in out
    assert re.search(r"torch at N=8: [\d,]+ steps/s .*, \d+x dm_control", out)
    assert figures["ratio"] == pytest.approx(figures["torch@8"] / figures["dm_control@1"])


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

    figures = prm.run("dual_arm", n_samples=300, k=5, queries=4)
    out = capsys.readouterr().out
    assert "| roadmap build | 300 samples, k=5 |" in out and "query, batched" in out
    assert figures["build_s"] > 0 and 0.0 <= figures["success"] <= 1.0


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
    from tests.training.test_train import config

    run = tmp_path / "sac"
    train(config("train.max_frames=256", "eval.attempts=1"), run)
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[f"runs.sac={run}", "queries.num=6", "queries.batched=true", "prm.n_samples=400"]
            + ["reference.n_samples=400", "logger.backend=none", f"cache_dir={tmp_path / 'cache'}"],
        )
    run_evaluation(cfg, tmp_path / "eval")
    (r,) = scaling.run([tmp_path / "eval"])
    out = capsys.readouterr().out
    assert "| dual_arm | 6 | 2 |" in out and "dual_arm: success" in out
    ours = json.loads((tmp_path / "eval" / "planner_sac.json").read_text())["queries"]
    ref = json.loads((tmp_path / "eval" / "planner_reference.json").read_text())["queries"]
    both = [(a["cost"], b["cost"]) for a, b in zip(ours, ref, strict=True) if a["success"] and b["success"]]
    if both:
        assert r["cost_ratio"] == pytest.approx(np.mean([a / b for a, b in both]))
    # the blocked fraction, by dense sampling of each straight line (not segment_valid)
    scene = load_scene("dual_arm", dtype=torch.float64)
    s, g = torch.tensor([q["start"] for q in ref]), torch.tensor([q["goal"] for q in ref])
    t = torch.linspace(0, 1, 2001, dtype=torch.float64)[:, None, None]
    points = (s + t * (g - s)).reshape(-1, 6)
    blocked = (~scene.is_valid(points).reshape(2001, -1).all(0)).double().mean().item()
    assert r["blocked"] == pytest.approx(blocked)
    assert r["prm_samples"] == 400 and r["prm_k"] == 10 and r["prm_build_s"] > 0
    assert r["success_paper"] == read_metric(run, "eval/success_rate_deterministic")[-1]["value"]
