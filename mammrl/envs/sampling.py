"""Moved to :mod:`mammrl.problem.sampling` (the planning problem sits below the environment);
this name re-exports it for code that still imports it from here."""

from mammrl.problem.sampling import *  # noqa: F403
from mammrl.problem.sampling import __all__  # noqa: F401
