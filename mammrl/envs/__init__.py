"""The MAMMDP: a batched TorchRL environment (torch checks) and a dm_control reference task.

The names are loaded on first use (PEP 562), so that the step rule
(:mod:`mammrl.envs.transition`) and :class:`EnvConfig` import without TorchRL: a planner can
step the MDP on plain tensors without the environment.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mammrl.envs.config import EnvConfig
    from mammrl.envs.factory import make_env
    from mammrl.envs.mammdp import MAMEnv
    from mammrl.envs.transition import goal_reached, goal_reward
    from mammrl.problem.queries import QuerySet, check_queries, make_query_set
    from mammrl.problem.sampling import Stream, stream_generator

#: public name -> the module that defines it
_HOMES = {
    "EnvConfig": "mammrl.envs.config",
    "MAMEnv": "mammrl.envs.mammdp",
    "QuerySet": "mammrl.problem.queries",
    "Stream": "mammrl.problem.sampling",
    "check_queries": "mammrl.problem.queries",
    "goal_reached": "mammrl.envs.transition",
    "goal_reward": "mammrl.envs.transition",
    "make_env": "mammrl.envs.factory",
    "make_query_set": "mammrl.problem.queries",
    "stream_generator": "mammrl.problem.sampling",
}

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


def __getattr__(name: str) -> Any:
    """Import a public name's module on first access."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
