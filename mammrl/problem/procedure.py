"""The learned planner's procedure: one frozen dataclass for the paper's settings and the
evaluation's, read by the planner, the checkpoints (a run's ``eval`` section), the
benchmarks and the sweep report.

It sits in the problem layer, below the agents, so that ``mammrl.agents.checkpoint`` can
read a run's procedure without importing the planners. The YAML files stay the user's
source of the configured procedures (:func:`configured` reads them); :data:`PAPER`, the
planner's default, is ``conf/preset/paper.yaml``'s (``tests/problem/test_procedure.py``
checks that they agree).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

__all__ = [
    "CONFIG_KEYS",
    "DEFAULT_FALLBACK",
    "DEFAULT_SHORTCUT",
    "FALLBACK_TIME_LIMIT",
    "PAPER",
    "PAPER_KEYS",
    "Procedure",
    "configured",
    "fallback_name",
    "given_options",
]


#: The fallback a user's planner gets unless told otherwise (``PolicyPlanner.from_run``,
#: ``python -m mammrl.plan``), and the seconds it may take per query.
DEFAULT_FALLBACK, FALLBACK_TIME_LIMIT = "rrt_connect", 1.0
#: Whether a user's planner shortcuts its learned paths unless told otherwise (the same two
#: entry points; the evaluation and the paper's procedure do not, to measure the policy's own).
DEFAULT_SHORTCUT = True


def fallback_name(value: Any) -> str | None:
    """A config's ``fallback``: an OMPL planner's name, or None for off (``false``, "none",
    "off"); the planner checks the name."""
    if value is False or (isinstance(value, str) and value.lower() in ("none", "off", "null")):
        return None
    return str(value)


#: The keys of a config's procedure (a run's ``eval`` section, ``conf/evaluate.yaml``), with
#: the function each value is cast by.
CONFIG_KEYS: dict[str, Callable[[Any], Any]] = {
    "attempts": int,
    "lazy_attempts": bool,
    "give_up": int,
    "sample_give_up": int,
    "final_approach": bool,
    "exact_moves": bool,
    "action_noise": float,
    "fallback": fallback_name,
}
#: The settings that make a procedure the paper's; ``action_noise`` acts only on samples,
#: which one attempt never draws.
PAPER_KEYS = ("attempts", "give_up", "shortcut", "final_approach", "exact_moves", "fallback")


@dataclass(frozen=True)
class Procedure:
    """How the learned planner plans a query (``mammrl.planners.policy``, docs/planning.md):
    ``attempts`` rollouts (the mean's, then samples while stuck), the shortest valid path
    kept (``lazy_attempts``: one after another, the first valid one), optionally ``shortcut``;
    ``give_up``: the mean's rollout ends unreached after this many steps without a new
    closest approach to the goal (0: never), a sampled one after ``sample_give_up`` such steps;
    ``final_approach`` lands on a visible goal within one step;
    ``exact_moves`` refuses moves that clip an obstacle between check points; ``action_noise``
    is a sampled move's noise on the mean (None: a stochastic actor samples its own policy);
    ``fallback`` is the OMPL planner that answers a query no learned rollout solves (None:
    off, the paper's)."""

    attempts: int = 1
    lazy_attempts: bool = False
    give_up: int = 0
    sample_give_up: int = 0
    final_approach: bool = False
    exact_moves: bool = False
    action_noise: float | None = None
    shortcut: bool = False
    fallback: str | None = None

    def as_options(self, keys: Iterable[str] | None = None) -> dict[str, Any]:
        """The settings as the planner's keyword arguments: ``keys`` of them (default all)."""
        values = asdict(self)
        return {key: values[key] for key in (values if keys is None else keys)}

    def with_config(self, section: Mapping[str, Any] | None) -> Procedure:
        """This procedure with a config section's non-null :data:`CONFIG_KEYS` over it."""
        return replace(self, **given_options(section))

    @property
    def is_paper(self) -> bool:
        """Whether this is the paper's procedure (one deterministic rollout, nothing else)."""
        return self.as_options(PAPER_KEYS) == PAPER.as_options(PAPER_KEYS)


def given_options(section: Mapping[str, Any] | None) -> dict[str, Any]:
    """The options a config section sets: its non-null values of :data:`CONFIG_KEYS`, cast."""
    section = section or {}
    return {key: cast(section[key]) for key, cast in CONFIG_KEYS.items() if section.get(key) is not None}


#: The paper's procedure: one deterministic rollout of the policy (``conf/preset/paper.yaml``).
PAPER = Procedure()


def configured(file: str = "evaluate.yaml", section: str | None = None) -> Procedure:
    """The procedure a shipped config file sets, the paper's under what it leaves null: by
    default ``python -m mammrl.evaluate``'s (``conf/evaluate.yaml``, also the latency
    benchmark's); ``configured("config.yaml", "eval")`` is training's held-out evaluation.
    The YAML is the one source of these procedures; :data:`PAPER` is the planner's default."""
    from omegaconf import OmegaConf

    from mammrl.paths import conf_dir

    cfg = OmegaConf.load(conf_dir() / file)
    return PAPER.with_config(cfg if section is None else cfg[section])
