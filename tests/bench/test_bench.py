"""The benchmark command runs and prints its table (tiny settings; speed targets are not tested)."""

import os
import re
import subprocess
import sys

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
    with pytest.raises(
        ValueError,
        match=r"unknown command 'nope'; usage: mammrl bench \{collision,env,learning,planner,prm\}",
    ):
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
