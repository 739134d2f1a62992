"""The ``mammrl`` command: ``mammrl bench <name> [options]``, ``mammrl plan RUN ...``.
Training is ``python -m mammrl.train`` (or the ``mammrl-train`` script): a Hydra app."""

from __future__ import annotations

import sys

COMMANDS = {"bench": "mammrl.bench", "plan": "mammrl.plan"}


def main(argv: list[str] | None = None) -> None:
    import importlib

    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] not in COMMANDS:
        got = repr(argv[0]) if argv else "nothing"
        raise SystemExit(f"usage: mammrl {{{','.join(COMMANDS)}}} ...; got {got}")
    importlib.import_module(COMMANDS[argv[0]]).main(argv[1:])
