"""The benchmark command runs and prints its table (tiny settings; speed targets are not tested)."""

import re

import pytest

from mammrl.bench import collision
from mammrl.bench import main as bench_main
from mammrl.cli import main as cli_main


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


def test_unknown_benchmark_and_command():
    with pytest.raises(SystemExit, match=r"usage: mammrl bench \{collision,env,learning\}.*got 'nope'"):
        bench_main(["nope"])
    with pytest.raises(SystemExit, match=r"usage: mammrl \{bench,plan\}.*got 'trian'"):
        cli_main(["trian"])


def test_env_benchmark_prints_table(capsys):
    from mammrl.bench import env

    figures = env.run("dual_arm", sizes=(1, 8), repeats=1)
    out = capsys.readouterr().out
    assert "| dm_control (MuJoCo checks) | 1 |" in out
    assert re.search(r"torch at N=8: [\d,]+ steps/s .*, \d+x dm_control", out)
    assert figures["ratio"] == pytest.approx(figures["torch@8"] / figures["dm_control@1"])
