"""Evaluation: planners on one query set, validated paths, Table 3 and the paper's figures."""

from mammrl.evaluation.core import PAPER_TABLE3, Evaluation, PlannerRecord, evaluate_planners

__all__ = ["PAPER_TABLE3", "Evaluation", "PlannerRecord", "evaluate_planners"]
