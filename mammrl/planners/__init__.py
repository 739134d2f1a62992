"""Planners: the learned one (a trained actor rolled out) share one result type."""

from mammrl.planners.policy import PolicyPlanner
from mammrl.planners.result import PlanResult, path_cost, validate_paths

__all__ = ["PlanResult", "PolicyPlanner", "path_cost", "validate_paths"]
