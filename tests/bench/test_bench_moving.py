"""``python -m mammrl.bench moving`` with tiny sizes: a tiny run on dual_arm_moving against the
space-time search and the naive plan, then the shifted phases; and the baselines alone."""

import re

import pytest

from mammrl.bench import moving
from tests.planners.test_moving import train_tiny_moving_run


@pytest.fixture(scope="module")
def moving_run(tmp_path_factory):
    return train_tiny_moving_run(tmp_path_factory.mktemp("moving") / "run")


def test_the_moving_benchmark_prints_every_row_and_the_verdicts(moving_run, capsys):
    figures = moving.run(str(moving_run), queries=6, single=2, time_limit=0.5, replan_queries=3)
    out = capsys.readouterr().out
    for row in (
        "learned",
        moving.SEARCH,
        "naive static plan",
        "learned, closed loop (replanning every step)",
    ):
        assert f"| {row} |" in out
    assert re.search(
        r"verdicts: success >= 0\.97, certified: (met|MISSED); .*closed loop >= 0\.95: (met|MISSED)", out
    )
    assert figures[moving.SEARCH]["certified"] and figures[moving.SEARCH]["dense_misses"] == 0
    assert figures[moving.SEARCH]["success"] >= 0.5  # the search solves most queries even in 0.5 s
    assert 0.0 <= figures["closed_loop"]["reached"] <= 1.0 and figures["learned"]["certified"]


def test_the_baselines_alone_and_bad_input(capsys):
    figures = moving.run(None, queries=4, time_limit=0.5, scene_name="triple_arm_moving")
    assert "learned" not in figures and "| naive static plan |" in capsys.readouterr().out
    with pytest.raises(ValueError, match="give a run"):
        moving.run(None, queries=4)
    with pytest.raises(ValueError, match="'dual_arm' has no moving obstacle"):
        moving.run(None, queries=4, scene_name="dual_arm")
