"""The planners that evaluation and the benchmarks run, by name: one entry per planner,
each with its factory and its kind.

``python -m mammrl.evaluate`` and ``python -m mammrl.bench latency`` iterate
:data:`REGISTRY` instead of wiring each baseline by hand, and label each row by its entry's
``kind`` ("learned", "sampling", "reference"); adding a baseline is one entry here (its
config section in ``conf/evaluate.yaml`` is then read under its name). Importing this module
does not import TorchRL: the learned entry loads its planner on first use.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from mammrl.planners.factory import make_ompl, make_prm, make_reference
from mammrl.planners.result import Planner
from mammrl.scene import Scene

__all__ = ["KINDS", "REGISTRY", "PlannerEntry", "baseline_rows", "get", "kinds_of"]

KINDS = ("learned", "sampling", "reference")


def _from_run(scene: Scene | None, section: Mapping[str, Any]) -> Planner:
    """A trained run's planner: ``section`` holds ``run`` (its directory or checkpoint), an
    optional ``scene`` config to plan on another scene, and the procedure's options. A run
    plans on its own scene (or that one), not on ``scene``: the caller compares the two
    (``python -m mammrl.evaluate`` refuses a run of another scene, naming both)."""
    from mammrl.planners.policy import PolicyPlanner

    options = {k: v for k, v in section.items() if k not in ("run", "scene")}
    return PolicyPlanner.from_run(section["run"], scene=section.get("scene"), **options)


@dataclass(frozen=True)
class PlannerEntry:
    """One planner of the registry. ``make(scene, section, **extra)`` builds it from its
    config section; ``cached``: it takes the roadmap cache (``cache_dir``); ``batched``: it
    plans a batch in one call (OMPL solves one problem per query, so it is timed so);
    ``per_planner``: its section lists ``planners``, one row ``<name>_<planner>`` each,
    which also take the evaluation's ``validate_step``."""

    name: str
    kind: str
    make: Callable[..., Planner]
    cached: bool = False
    batched: bool = True
    per_planner: bool = False

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"planner {self.name!r}: kind {self.kind!r} is unknown; expected one of {KINDS}")

    def factory(
        self, section: Mapping[str, Any], cache_dir: str | Path | None = None
    ) -> Callable[[Scene], Planner]:
        """``scene -> planner`` for ``section``: a picklable partial, so that a layout sweep's
        worker processes rebuild it (:class:`~mammrl.planners.layouts.PerLayoutPlanner`)."""
        extra = {"cache_dir": cache_dir} if self.cached else {}
        return partial(self.make, section=dict(section), **extra)


#: name -> entry, in the order of the rows of Table 3 and of the latency table
REGISTRY: dict[str, PlannerEntry] = {
    entry.name: entry
    for entry in (
        PlannerEntry("learned", "learned", _from_run),
        PlannerEntry("prm", "sampling", make_prm, cached=True),
        PlannerEntry("reference", "reference", make_reference, cached=True),
        PlannerEntry("ompl", "sampling", make_ompl, batched=False, per_planner=True),
    )
}


def get(name: str) -> PlannerEntry:
    """The entry of ``name``; an unknown name is a ``ValueError`` naming the known ones."""
    if name not in REGISTRY:
        raise ValueError(f"unknown planner {name!r}; known planners: {list(REGISTRY)}")
    return REGISTRY[name]


def baseline_rows(
    sections: Mapping[str, Mapping[str, Any] | None], sep: str = "_", validate_step: float | None = None
) -> Iterator[tuple[str, PlannerEntry, dict[str, Any]]]:
    """(row name, entry, its section) for every baseline (every entry but the learned one)
    that ``sections`` (entry name -> config section; a missing one: the defaults) enables:
    an entry with ``enabled: false`` gives no row, one with ``per_planner`` a row
    ``<name><sep><planner>`` per listed planner. ``enabled`` stays in the section (the
    factories accept it); ``validate_step``, if given, goes to the per-planner rows."""
    unknown = sorted(set(sections) - set(REGISTRY))
    if unknown:
        get(unknown[0])
    for entry in REGISTRY.values():
        if entry.kind == "learned":
            continue
        section = dict(sections.get(entry.name) or {})
        if not section.get("enabled", True):
            continue
        if not entry.per_planner:
            yield entry.name, entry, section
            continue
        rest = {k: v for k, v in section.items() if k != "planners"}
        step = {} if validate_step is None else {"validate_step": float(validate_step)}
        for planner in section.get("planners") or []:
            yield f"{entry.name}{sep}{planner}", entry, {**rest, "planner": planner, **step}


def kinds_of(rows: Mapping[str, str]) -> dict[str, str]:
    """row name -> its kind, from row name -> entry name."""
    return {row: get(name).kind for row, name in rows.items()}
