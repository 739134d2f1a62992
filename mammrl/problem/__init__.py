"""The planning problem, below the environment and the planners: query sets, the one input
check every planner calls, and the random streams of a seed. Imports only the scene and the
shared input checks, never TorchRL, so that a planner can check a query without the RL stack."""

from mammrl.problem.queries import QuerySet, check_plan_inputs, check_queries, make_query_set
from mammrl.problem.sampling import Stream, stream_generator

__all__ = [
    "QuerySet",
    "Stream",
    "check_plan_inputs",
    "check_queries",
    "make_query_set",
    "stream_generator",
]
