"""The base class of the project's user errors, so that a command can tell bad input from a bug.

The lowest layer: it imports nothing of the project, so the command line (:mod:`mammrl.cli`)
recognises every user error without importing torch or the modules that raise them.
"""

from __future__ import annotations

__all__ = ["UserError"]


class UserError(ValueError):
    """Bad input a user gave (a file, a name, a value): reported as one ``error:`` line, status 2.

    A ``ValueError``, so that code catching bad values (``except ValueError``) still catches
    every subclass; the message names the file, field or value and says what was expected."""
