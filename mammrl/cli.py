"""The ``mammrl`` command (``mammrl bench <name> [options]``, ``mammrl plan RUN ...``) and the
error reporting every command shares. Training is ``python -m mammrl.train`` (or the
``mammrl-train`` script) and evaluation ``python -m mammrl.evaluate``: Hydra apps, run through
:func:`hydra_command`.

Exit statuses of every command: 0 done, 1 ran but did not succeed (``plan``: a query was not
solved), 2 bad input. Bad input is printed as one line ``error: <message>`` on stderr, without
a traceback; argparse's own errors (an unknown option, a missing argument) already exit 2, and
Hydra's (an unknown config choice such as ``scene=nonexistent``, an unknown key, a malformed
override) are turned into that line too.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import os
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path

from mammrl.errors import UserError

__all__ = [
    "COMMANDS",
    "EXIT_FAILED",
    "EXIT_USAGE",
    "command",
    "dispatch",
    "error_status",
    "hydra_command",
    "hydra_message",
    "remove_if_only_hydra",
    "main",
    "user_errors",
    "vector",
]

COMMANDS = {"bench": "mammrl.bench", "plan": "mammrl.plan"}
EXIT_FAILED = 1
EXIT_USAGE = 2

Main = Callable[[list[str] | None], int | None]
#: Hydra's job log files, which it creates in the run directory before the app starts
HYDRA_LOGS = ("train.log", "evaluate.log")
_STARTED = time.time()  # this process's start (cli is imported before any Hydra app runs)


def user_errors() -> tuple[type[Exception], ...]:
    """The exception types a command reports as bad input rather than as a bug.

    The project raises these, with a message naming the file, field or value, for what a user
    gave it: ``ValueError`` (a wrong shape, NaN, a configuration outside the limits or in
    collision, a bad query or JSON file), its subclass :class:`~mammrl.errors.UserError` (the
    base of the project's own kinds: ``SceneError``, ``ConfigError``, ``CheckpointError`` for a
    missing, corrupted or mismatched run, ...), ``TypeError`` (non-numeric input) and the
    ``OSError`` kinds that mean a path the user named is wrong. Everything else (a
    ``RuntimeError`` from torch, a ``KeyError``, ...) is a bug and keeps its traceback.
    """
    return (
        UserError,
        ValueError,
        TypeError,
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
    ``.hydra/`` record and job log), so that a command refused for bad input leaves nothing.

    A directory that holds more (``resume=DIR`` on a directory that is not a run) is kept,
    less the empty job log that Hydra created in it for this process."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return
    if {p.name for p in run_dir.iterdir()} <= {".hydra", *HYDRA_LOGS}:
        shutil.rmtree(run_dir, ignore_errors=True)
        return
    for name in HYDRA_LOGS:
        log = run_dir / name
        stat = log.stat() if log.is_file() else None
        if stat is not None and stat.st_size == 0 and stat.st_mtime >= _STARTED - 1.0:
            log.unlink()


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


def hydra_message(e: BaseException) -> str:
    """Hydra's multi-line report of a config error as one line: its sentences joined by "; ",
    a list of options (Hydra's tab-indented lines) joined by commas after its heading, the
    config search path left out and OmegaConf's cause (``Key 'x' is not in struct``) added."""
    parts: list[str] = []
    for line in str(e).split("Config search path:")[0].splitlines():
        text = line.strip()
        if not text:
            continue
        if line[:1].isspace() and parts and parts[-1].endswith(":"):
            parts[-1] += f" {text}"
        elif line[:1].isspace() and parts and ":" in parts[-1]:
            parts[-1] += f", {text}"
        else:
            parts.append(text)
    message = "; ".join(p.removesuffix(".") for p in parts)
    override = getattr(e, "override", None)  # OverrideParseException: the override it could not read
    if override and str(override) not in message:
        message = f"override {override!r}: {message}"
    cause = e.__cause__
    if cause is not None and str(cause).strip():
        message += f" ({str(cause).strip().splitlines()[0]})"
    return message


def hydra_command(app: Callable[[], object]) -> Callable[[], int]:
    """Wrap a Hydra app (a function decorated by ``hydra.main``, called without arguments) as a
    command returning its status: Hydra's errors about the command line (an unknown config
    choice or key, a malformed override: ``hydra.errors.CompactHydraException``), which Hydra
    would print over several lines with status 1 before anything runs, become one line
    ``error: <message>`` and status 2. The app reports its own bad input (:func:`error_status`);
    anything else keeps its traceback."""
    from hydra.errors import CompactHydraException

    @functools.wraps(app)
    def wrapper() -> int:
        before = os.environ.get("HYDRA_FULL_ERROR")
        os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra raises instead of printing and exiting 1
        try:
            app()
        except CompactHydraException as e:
            print(f"error: {hydra_message(e)}", file=sys.stderr)
            return EXIT_USAGE
        finally:
            if before is None:
                os.environ.pop("HYDRA_FULL_ERROR", None)
            else:
                os.environ["HYDRA_FULL_ERROR"] = before
        return 0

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
