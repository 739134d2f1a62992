"""A sweep's jobs, their status and their groups: what ``mammrl.evaluate sweep=DIR`` plans with
and what ``mammrl.report`` aggregates.

A job is a directory below the sweep with a run config (``config.yaml``, or Hydra's
``.hydra/config.yaml`` for a job that failed before writing its own). Its status is
``finished`` (``done.json``), ``failed`` (``failed.json``, written by ``mammrl.train`` with the
error) or ``unfinished`` (neither: still running, or killed). Jobs are grouped by every config
value that varies across the sweep except the seed (the swept overrides), and a group is
named by those values, e.g. ``algo.beta=0.05,her.k=2``; where only the algorithm varies, or
nothing does, by the algorithm's name.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

__all__ = ["Job", "find_jobs", "group_jobs"]

# keys that differ between the jobs of one sweep without being swept
_NOT_SWEPT = ("seed", "resume", "logger.name")


@dataclass
class Job:
    path: Path
    config: dict[str, Any]
    status: str  # finished | failed | unfinished
    error: str = ""
    group: str = ""

    @property
    def seed(self) -> int:
        return int(self.config.get("seed", 0))

    @property
    def algo(self) -> str:
        return str(self.config.get("algo", {}).get("name", "?"))

    @property
    def name(self) -> str:
        """``<group>-seed<seed>``: the job's planner name in the sweep's Table 3."""
        return f"{self.group}-seed{self.seed}"


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix[:-1]: d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(_flatten(v, f"{prefix}{k}."))
    return out


def _job(path: Path) -> Job | None:
    cfg_file = path / "config.yaml"
    if not cfg_file.is_file():
        cfg_file = path / ".hydra" / "config.yaml"
    if not cfg_file.is_file():
        return None
    config = yaml.safe_load(cfg_file.read_text()) or {}
    if "algo" not in config:  # e.g. the sweep's own evaluation directory
        return None
    if (path / "done.json").is_file():
        return Job(path, config, "finished")
    if (path / "failed.json").is_file():
        return Job(path, config, "failed", json.loads((path / "failed.json").read_text()).get("error", "?"))
    return Job(path, config, "unfinished")


def _overrides(job: Job) -> dict[str, Any] | None:
    """The job's command-line overrides (Hydra's ``.hydra/overrides.yaml``), key -> value."""
    path = job.path / ".hydra" / "overrides.yaml"
    if not path.is_file():
        return None
    items = [str(o).lstrip("+~") for o in yaml.safe_load(path.read_text()) or []]
    return dict(o.split("=", 1) for o in items if "=" in o)


def _config_values(job: Job) -> dict[str, Any]:
    return _flatten({k: v for k, v in job.config.items() if k != "hydra"})


def _varying(values: list[dict[str, Any]], keys: list[str] | None = None) -> list[str]:
    """The keys (of ``keys``, default all) whose values differ across ``values``, seed aside."""
    keys = sorted({k for v in values for k in v}) if keys is None else keys
    return [
        k
        for k in keys
        if k not in _NOT_SWEPT
        and len({json.dumps(v.get(k), sort_keys=True, default=str) for v in values}) > 1
    ]


def _follows_name(key: str, values: list[dict[str, Any]], section: str) -> bool:
    """Whether ``key`` of ``section`` is the same for all jobs with the same ``<section>.name``
    (it comes with the group choice, e.g. algo=td3's ``policy_delay``)."""
    if not key.startswith(f"{section}.") or key == f"{section}.name":
        return False
    names = {v.get(f"{section}.name") for v in values}
    return all(not _varying([v for v in values if v.get(f"{section}.name") == n], [key]) for n in names)


def group_jobs(jobs: list[Job]) -> dict[str, list[Job]]:
    """Set each job's ``group`` (the values of the swept keys) and return the groups in order.

    The swept keys are the overrides that vary across the jobs (Hydra's record of each job's
    command line), or, for jobs without that record, the config values that vary; there a
    key of the ``algo`` or ``scene`` section that follows from its ``name`` is not counted."""
    overrides = [_overrides(j) for j in jobs]
    if jobs and all(o is not None for o in overrides):
        values = overrides
        swept = _varying(values)
    else:
        values = [_config_values(j) for j in jobs]
        swept = _varying(values)
        swept = [k for k in swept if not any(_follows_name(k, values, s) for s in ("algo", "scene"))]
    groups: dict[str, list[Job]] = {}
    for job, v in zip(jobs, values, strict=True):
        only_algo = set(swept) <= {"algo", "algo.name"}
        job.group = job.algo if only_algo else ",".join(f"{k}={v.get(k)}" for k in swept)
        groups.setdefault(job.group, []).append(job)
    return groups


def find_jobs(sweep_dir: Path) -> list[Job]:
    """Every job below ``sweep_dir``, grouped (:func:`group_jobs`), sorted by path."""
    sweep_dir = Path(sweep_dir)
    if sweep_dir.exists() and not sweep_dir.is_dir():
        raise NotADirectoryError(
            f"sweep directory {str(sweep_dir)!r} is a file, not a directory; expected the "
            "directory of a sweep (a --multirun's hydra.sweep.dir, holding its jobs)"
        )
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"sweep directory {str(sweep_dir)!r} does not exist")
    candidates = {
        p.parent
        for p in sweep_dir.rglob("config.yaml")
        if p.parent.name != ".hydra" and "wandb" not in p.relative_to(sweep_dir).parts  # wandb's own
    }
    candidates |= {p.parent.parent for p in sweep_dir.rglob(".hydra/config.yaml")}
    jobs = [j for j in (_job(p) for p in sorted(candidates)) if j is not None]
    group_jobs(jobs)
    return jobs
