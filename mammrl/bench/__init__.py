"""Benchmarks: ``python -m mammrl.bench <name>`` prints a table with the machine, the
command and the figures. Speeds are ratios against a baseline measured in the same run."""

from __future__ import annotations

import sys

from mammrl.cli import dispatch

BENCHMARKS = {
    "collision": "mammrl.bench.collision",
    "env": "mammrl.bench.env",
    "latency": "mammrl.bench.latency",
    "layouts": "mammrl.bench.layouts",
    "moving": "mammrl.bench.moving",
    "learning": "mammrl.bench.learning",
    "planner": "mammrl.bench.planner",
    "prm": "mammrl.bench.prm",
    "scaling": "mammrl.bench.scaling",
    "trajectory": "mammrl.bench.trajectory",
    "workcells": "mammrl.bench.workcells",
}


def main(argv: list[str] | None = None) -> int:
    from mammrl.runtime import tune_malloc

    tune_malloc()
    return dispatch("python -m mammrl.bench", BENCHMARKS, sys.argv[1:] if argv is None else argv)
