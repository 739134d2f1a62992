"""Planners: the learned one (a trained actor rolled out), PRM, the reference and OMPL keep
one contract (:class:`Planner`) and share one result type.

The names are loaded on first use (PEP 562), so that importing a classical planner
(``mammrl.planners.prm``, ``mammrl.planners.ompl``) does not import the learned planner and,
through it, TorchRL.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mammrl.planners.factory import make_ompl, make_prm, make_reference
    from mammrl.planners.policy import PAPER_PROCEDURE, PolicyPlanner
    from mammrl.planners.prm import PRMParams, PRMPlanner
    from mammrl.planners.result import Planner, PlanResult, path_cost, path_costs, validate_paths

#: public name -> the module that defines it
_HOMES = {
    "PAPER_PROCEDURE": "policy",
    "PRMParams": "prm",
    "PRMPlanner": "prm",
    "PlanResult": "result",
    "Planner": "result",
    "PolicyPlanner": "policy",
    "make_ompl": "factory",
    "make_prm": "factory",
    "make_reference": "factory",
    "path_cost": "result",
    "path_costs": "result",
    "validate_paths": "result",
}

__all__ = [
    "PAPER_PROCEDURE",
    "PRMParams",
    "PRMPlanner",
    "PlanResult",
    "Planner",
    "PolicyPlanner",
    "make_ompl",
    "make_prm",
    "make_reference",
    "path_cost",
    "path_costs",
    "validate_paths",
]


def __getattr__(name: str) -> Any:
    """Import a public name's module on first access."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
