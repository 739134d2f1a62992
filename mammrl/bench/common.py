"""Shared benchmark plumbing: the machine line, median timing, and the Markdown table."""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from collections.abc import Callable

import torch

__all__ = ["check_counts", "int_list", "machine_line", "median_time", "print_table"]


def check_counts(low: int = 1, options: bool = True, **counts: int) -> None:
    """Raise ``ValueError`` naming the first count that is not an integer >= ``low``: as the
    command-line option (``sizes=...`` is ``--sizes``, ``_`` for ``-``), or with
    ``options=False`` as the keyword argument of a benchmark's ``run``."""
    for name, value in counts.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            given = f"--{name.replace('_', '-')} {value!r}" if options else f"{name}={value!r}"
            raise ValueError(f"{given} is invalid; expected an integer >= {low}")


def int_list(option: str, text: str, low: int = 1) -> tuple[int, ...]:
    """A comma-separated option value (``--sizes 1,256,4096``) as integers >= ``low``; a
    ``ValueError`` naming the option and the value otherwise."""
    try:
        values = tuple(int(s) for s in text.split(","))
    except ValueError:
        values = ()
    if not values or any(v < low for v in values):
        raise ValueError(
            f"{option} {text!r} is invalid; expected comma-separated integers >= {low} (e.g. 1,256,4096)"
        )
    return values


def _cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine_line(device: torch.device) -> str:
    import mujoco

    from mammrl.runtime import tune_malloc

    parts = [
        f"{platform.system()} {platform.machine()}",
        f"{_cpu_model()} ({os.cpu_count()} cores)",
        f"python {platform.python_version()}",
        f"torch {torch.__version__} ({torch.get_num_threads()} threads)",
        f"mujoco {mujoco.__version__}",
        f"malloc tuning {'on' if tune_malloc() else 'off'}",
    ]
    if device.type == "cuda":
        parts.append(torch.cuda.get_device_name(device))
    return ", ".join(parts)


def median_time(
    fn: Callable[[], object], repeats: int, device: torch.device, min_time: float = 0.05
) -> float:
    """Median over ``repeats`` of the seconds per call of ``fn``; each repeat loops ``fn``
    until ``min_time`` has passed, so that tiny calls are timed over many runs."""

    def sync():
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    fn()
    sync()
    times = []
    for _ in range(repeats):
        n, start = 0, time.perf_counter()
        while True:
            fn()
            n += 1
            sync()
            elapsed = time.perf_counter() - start
            if elapsed >= min_time:
                break
        times.append(elapsed / n)
    return statistics.median(times)


def print_table(title: str, device: torch.device, header: list[str], rows: list[list[str]]) -> None:
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"table row {row[:1]} has {len(row)} cells for {len(header)} columns {header}")
    print(f"## {title}\n")
    print(f"machine: {machine_line(device)}")
    print(f"command: {' '.join(['python -m mammrl.bench', *sys.argv[1:]])}\n")
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print()
