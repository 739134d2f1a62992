"""Planners: the learned one (a trained actor rolled out) and PRM share one result type."""

from mammrl.planners.factory import make_ompl, make_prm, make_reference
from mammrl.planners.policy import PAPER_PROCEDURE, PolicyPlanner
from mammrl.planners.prm import PRMParams, PRMPlanner
from mammrl.planners.result import PlanResult, path_cost, path_costs, validate_paths

__all__ = [
    "PAPER_PROCEDURE",
    "PRMParams",
    "PRMPlanner",
    "PlanResult",
    "PolicyPlanner",
    "make_ompl",
    "make_prm",
    "make_reference",
    "path_cost",
    "path_costs",
    "validate_paths",
]
