"""Agents: goal-conditioned networks, HER, and the algorithms that share one training loop.

An algorithm is a small module beside its config dataclass; ``ALGORITHMS`` maps each
algorithm's ``name`` (the ``algo.name`` of the Hydra config, ``conf/algo/<name>.yaml``) to both.
"""

from mammrl.agents.base import Algorithm
from mammrl.agents.her import HERConfig, HindsightReplay, MDPHERReplayBuffer
from mammrl.agents.networks import NetworkConfig
from mammrl.agents.sac import SAC, SACConfig
from mammrl.agents.sac_no_entropy import SACNoEntropy, SACNoEntropyConfig
from mammrl.agents.td3 import TD3, TD3Config

ALGORITHMS = {
    cls.name: (cls, cfg)
    for cls, cfg in ((SAC, SACConfig), (SACNoEntropy, SACNoEntropyConfig), (TD3, TD3Config))
}

__all__ = [
    "ALGORITHMS",
    "Algorithm",
    "HERConfig",
    "HindsightReplay",
    "MDPHERReplayBuffer",
    "NetworkConfig",
    "make_algorithm",
]


def make_algorithm(name: str, scene, alpha: float, action_spec, net: NetworkConfig, **algo_cfg) -> Algorithm:
    """Build ``ALGORITHMS[name]`` with its config from keyword arguments."""
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; expected one of {list(ALGORITHMS)}")
    cls, cfg_cls = ALGORITHMS[name]
    cfg = cfg_cls(**algo_cfg)
    return cls(scene, alpha, action_spec, net, cfg)
