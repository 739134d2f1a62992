"""The baselines built from a config section: one place that turns ``prm:``, ``reference:``
and each of ``ompl:``'s planners (``conf/evaluate.yaml``, or a plain dict from a benchmark)
into planners.

A section may hold the planner's parameters and an ``enabled`` switch, which is the
caller's to read; any other key is an error naming ``<section>.<key>``, so a misspelt
parameter never silently falls back to its default. A bad value is an error naming
``<section>.<key>`` and what was expected.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

from mammrl.planners.ompl import OMPLParams, OMPLPlanner
from mammrl.planners.prm import DEFAULT_CACHE_DIR, PRMParams, PRMPlanner
from mammrl.planners.reference import ReferencePlanner
from mammrl.scene import Scene

__all__ = ["make_ompl", "make_prm", "make_reference"]

PRM_KEYS = tuple(f.name for f in fields(PRMParams))
REFERENCE_KEYS = ("n_samples", "seed", "edge_step", "lazy")  # k follows from n_samples and the dimension
OMPL_KEYS = tuple(f.name for f in fields(OMPLParams))


def _params(section: Mapping[str, Any] | None, keys: tuple[str, ...], name: str) -> dict[str, Any]:
    # lazy: null is the caller's to decide (mammrl.evaluate: a layout sweep); here the default
    given = {
        str(k): v for k, v in (section or {}).items() if k != "enabled" and not (k == "lazy" and v is None)
    }
    unknown = sorted(set(given) - set(keys))
    if unknown:
        raise ValueError(f"{name}.{unknown[0]} is unknown; expected some of {list(keys)} (and enabled)")
    return given


def make_prm(
    scene: Scene,
    section: Mapping[str, Any] | None = None,
    cache_dir: str | Path | None = DEFAULT_CACHE_DIR,
    name: str = "prm",
) -> PRMPlanner:
    """The paper's PRM baseline from ``section`` (n_samples, k, edge_step, seed; the rest default).
    ``name`` is the section's name in error messages."""
    return _build(PRMPlanner, scene, _params(section, PRM_KEYS, name), name, cache_dir=cache_dir)


def make_reference(
    scene: Scene,
    section: Mapping[str, Any] | None = None,
    cache_dir: str | Path | None = DEFAULT_CACHE_DIR,
    name: str = "reference",
) -> ReferencePlanner:
    """The near-optimal reference from ``section`` (n_samples, seed, edge_step; the rest default).
    ``name`` is the section's name in error messages."""
    return _build(ReferencePlanner, scene, _params(section, REFERENCE_KEYS, name), name, cache_dir=cache_dir)


def make_ompl(scene: Scene, section: Mapping[str, Any] | None = None, name: str = "ompl") -> OMPLPlanner:
    """An OMPL baseline from ``section`` (planner, time_limit, simplify, validate_step, seed;
    the rest default). ``name`` is the section's name in error messages."""
    return _build(OMPLPlanner, scene, _params(section, OMPL_KEYS, name), name)


def _build(cls, scene: Scene, params: dict[str, Any], name: str, **extra: Any):
    """``cls(scene, ...)`` with a bad parameter's error prefixed by the section's name."""
    try:
        return cls(scene, **extra, **params)
    except ValueError as e:
        raise ValueError(f"{name}.{e}") from None
