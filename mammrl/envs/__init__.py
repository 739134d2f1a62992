"""The MAMMDP: a batched TorchRL environment (torch checks) and a dm_control reference task."""

from mammrl.envs.config import EnvConfig
from mammrl.envs.factory import make_env
from mammrl.envs.mammdp import MAMEnv
from mammrl.envs.transition import goal_reached, goal_reward
from mammrl.problem.queries import QuerySet, check_queries, make_query_set
from mammrl.problem.sampling import Stream, stream_generator

__all__ = [
    "EnvConfig",
    "MAMEnv",
    "QuerySet",
    "Stream",
    "check_queries",
    "goal_reached",
    "goal_reward",
    "make_env",
    "make_query_set",
    "stream_generator",
]
