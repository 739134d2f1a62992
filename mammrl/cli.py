"""The ``mammrl`` command (``mammrl bench <name> [options]``, ``mammrl plan RUN ...``) and the
error reporting every command shares. Training is ``python -m mammrl.train`` (or the
``mammrl-train`` script): a Hydra app.

Exit statuses of every command: 0 done, 1 ran but did not succeed (``plan``: a query was not
solved), 2 bad input. Bad input is printed as one line ``error: <message>`` on stderr, without
a traceback; argparse's own errors (an unknown option, a missing argument) already exit 2.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

__all__ = [
    "COMMANDS",
    "EXIT_FAILED",
    "EXIT_USAGE",
    "command",
    "dispatch",
    "error_status",
    "remove_if_only_hydra",
    "main",
    "user_errors",
    "vector",
]

COMMANDS = {"bench": "mammrl.bench", "plan": "mammrl.plan"}
EXIT_FAILED = 1
EXIT_USAGE = 2

Main = Callable[[list[str] | None], int | None]


def user_errors() -> tuple[type[Exception], ...]:
    """The exception types a command reports as bad input rather than as a bug.

    The project raises these, with a message naming the file, field or value, for what a user
    gave it: ``ValueError`` (a wrong shape, NaN, a configuration outside the limits or in
    collision, a bad query or JSON file; ``SceneError`` is one), ``TypeError`` (non-numeric
    input), ``CheckpointError`` (a missing, corrupted or mismatched run) and the ``OSError``
    kinds that mean a path the user named is wrong. Everything else (a ``RuntimeError`` from
    torch, a ``KeyError``, ...) is a bug and keeps its traceback.
    """
    from mammrl.agents.checkpoint import CheckpointError  # lazily: torch is not needed to parse argv

    return (
        ValueError,
        TypeError,
        CheckpointError,
        FileNotFoundError,
        IsADirectoryError,
        NotADirectoryError,
        PermissionError,
    )


def error_status(e: Exception, run_dir: Path | None = None) -> int:
    """Report ``e`` as ``error: <message>`` and return status 2 if it is bad input
    (:func:`user_errors`), first removing a Hydra app's ``run_dir`` if Hydra's files are all it
    holds (:func:`remove_if_only_hydra`); re-raise ``e`` otherwise, traceback and all."""
    if not isinstance(e, user_errors()):
        raise e
    if run_dir is not None:
        remove_if_only_hydra(run_dir)
    print(f"error: {e}", file=sys.stderr)
    return EXIT_USAGE


def remove_if_only_hydra(run_dir: Path) -> None:
    """Remove a Hydra app's run directory that holds nothing but what Hydra put there (its
    ``.hydra/`` record and job log), so that a command refused for bad input leaves nothing."""
    run_dir = Path(run_dir)
    if run_dir.is_dir() and {p.name for p in run_dir.iterdir()} <= {".hydra", "train.log", "evaluate.log"}:
        shutil.rmtree(run_dir, ignore_errors=True)


def command(main: Main) -> Callable[[list[str] | None], int]:
    """Wrap a command's ``main(argv) -> status``: a :func:`user_errors` exception becomes
    ``error: <message>`` on stderr and status 2, so ``sys.exit(main())`` reports it cleanly."""

    @functools.wraps(main)
    def wrapper(argv: list[str] | None = None) -> int:
        try:
            return main(argv) or 0
        except Exception as e:
            return error_status(e)

    return wrapper


def dispatch(prog: str, commands: dict[str, str], argv: list[str]) -> int:
    """Run the sub-command ``argv[0]`` (a module of ``commands`` with a ``main(argv)``) on the
    rest of ``argv``; an unknown or missing name is a ``ValueError`` listing the names."""
    usage = f"usage: {prog} {{{','.join(commands)}}} ..."
    if argv[:1] in (["-h"], ["--help"]):
        print(usage)
        return 0
    if not argv or argv[0] not in commands:
        got = f"unknown command {argv[0]!r}" if argv else "no command given"
        raise ValueError(f"{got}; {usage}")
    return importlib.import_module(commands[argv[0]]).main(argv[1:]) or 0


def vector(text: str) -> list[float]:
    """An argparse type: a configuration typed as numbers separated by spaces or commas."""
    try:
        return [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by spaces or commas, got {text!r}"
        ) from None


@command
def main(argv: list[str] | None = None) -> int:
    return dispatch("mammrl", COMMANDS, sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    sys.exit(main())
