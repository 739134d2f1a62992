"""Run logging: a tidy ``metrics.csv`` always, wandb through TorchRL's WandbLogger optionally.

``metrics.csv`` has one row per (log point, metric): ``frames, episodes, updates, time_s,
metric, value``. Metric names are stable (see docs/metrics.md): ``train/*``, ``eval/*``,
``loss/*``, ``time/*``. wandb runs offline unless ``logger.mode=online``; it never prompts.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any

__all__ = ["RunLogger", "read_metric"]

CSV_FIELDS = ["frames", "episodes", "updates", "time_s", "metric", "value"]


def read_metric(run_dir: Path, metric: str) -> list[dict[str, float]]:
    """The rows of one metric in a run's metrics.csv, in order: dicts with the numeric
    ``frames``, ``episodes``, ``updates``, ``time_s`` and ``value``."""
    with open(Path(run_dir) / "metrics.csv") as f:
        return [
            {k: float(r[k]) for k in ("frames", "episodes", "updates", "time_s", "value")}
            for r in csv.DictReader(f)
            if r["metric"] == metric
        ]


class RunLogger:
    def __init__(self, run_dir: Path, logger_cfg: dict[str, Any], config: dict[str, Any], exp_name: str):
        self.run_dir = Path(run_dir)
        self.csv_path = self.run_dir / "metrics.csv"
        new = not self.csv_path.exists()
        self._file = open(self.csv_path, "a", newline="")
        self._csv = csv.DictWriter(self._file, fieldnames=CSV_FIELDS)
        if new:
            self._csv.writeheader()
        self.wandb = None
        if logger_cfg.get("backend", "none") == "wandb":
            self.wandb = _make_wandb(self.run_dir, logger_cfg, config, exp_name)

    def log(self, metrics: dict[str, float], frames: int, episodes: int, updates: int, time_s: float) -> None:
        for k, v in metrics.items():
            if v is None or (isinstance(v, float) and math.isnan(v)):
                continue
            self._csv.writerow(
                {
                    "frames": frames,
                    "episodes": episodes,
                    "updates": updates,
                    "time_s": round(time_s, 3),
                    "metric": k,
                    "value": float(v),
                }
            )
        self._file.flush()
        if self.wandb is not None:
            for k, v in metrics.items():
                if v is not None and not (isinstance(v, float) and math.isnan(v)):
                    self.wandb.log_scalar(k, float(v), step=frames)

    def log_table(self, name: str, columns: list[str], rows: list[list[Any]]) -> None:
        if self.wandb is not None:
            import wandb

            self.wandb.experiment.log({name: wandb.Table(columns=columns, data=rows)})

    def close(self) -> None:
        self._file.close()
        if self.wandb is not None:
            self.wandb.experiment.finish()
            import wandb

            # the wandb service writes the run's files asynchronously, so after finish() they
            # may still be incomplete; shutting the service down waits for them, and a caller
            # that reads the run after close() finds it whole. Skipped if the caller has a run
            # of its own open.
            if wandb.run is None:
                wandb.teardown()


def _make_wandb(run_dir: Path, cfg: dict[str, Any], config: dict[str, Any], exp_name: str):
    from torchrl.record.loggers.wandb import WandbLogger

    mode = cfg.get("mode", "offline")
    if mode not in ("offline", "online", "disabled"):
        raise ValueError(
            f"logger.mode {mode!r} is unknown; expected one of ['offline', 'online', 'disabled']"
        )
    os.environ.setdefault("WANDB_SILENT", "true")
    if mode != "online":
        os.environ["WANDB_MODE"] = mode  # never asks for a login
    return WandbLogger(
        exp_name=cfg.get("name") or exp_name,
        offline=mode != "online",
        save_dir=str(run_dir),
        project=cfg.get("project", "mammrl"),
        group=cfg.get("group"),
        job_type=cfg.get("job_type", "train"),
        config=config,
        mode=mode,
    )
