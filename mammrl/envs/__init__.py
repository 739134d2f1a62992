"""The MAMMDP: a batched TorchRL environment (torch checks) and a dm_control reference task."""

from mammrl.envs.config import EnvConfig
from mammrl.envs.factory import make_env
from mammrl.envs.mammdp import MAMEnv
from mammrl.envs.queries import QuerySet, check_queries, make_query_set

__all__ = ["EnvConfig", "MAMEnv", "QuerySet", "check_queries", "make_env", "make_query_set"]
