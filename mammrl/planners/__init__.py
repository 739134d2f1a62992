"""Planners: the learned one (a trained actor rolled out) and PRM share one result type."""

from mammrl.planners.policy import PAPER_PROCEDURE, PolicyPlanner
from mammrl.planners.prm import PRMParams, PRMPlanner
from mammrl.planners.result import PlanResult, path_cost, validate_paths

__all__ = [
    "PAPER_PROCEDURE",
    "PRMParams",
    "PRMPlanner",
    "PlanResult",
    "PolicyPlanner",
    "path_cost",
    "validate_paths",
]
