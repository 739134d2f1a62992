"""Benchmarks: ``python -m mammrl.bench <name>`` prints a table with the machine, the
command and the figures. Speeds are ratios against a baseline measured in the same run."""

from __future__ import annotations

import importlib
import sys

BENCHMARKS = {
    "collision": "mammrl.bench.collision",
    "env": "mammrl.bench.env",
    "learning": "mammrl.bench.learning",
    "planner": "mammrl.bench.planner",
    "prm": "mammrl.bench.prm",
}


def main(argv: list[str] | None = None) -> None:
    from mammrl.runtime import tune_malloc

    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] not in BENCHMARKS:
        got = repr(argv[0]) if argv else "nothing"
        raise SystemExit(f"usage: mammrl bench {{{','.join(BENCHMARKS)}}} [options]; got {got}")
    tune_malloc()
    importlib.import_module(BENCHMARKS[argv[0]]).main(argv[1:])
