"""``python -m mammrl.train [overrides]``: train an agent with the Hydra config in conf/."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("WANDB_MODE", "offline")

import hydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

from mammrl.training.loop import train  # noqa: E402


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float:
    hydra_cfg = HydraConfig.get()
    metrics = train(cfg, hydra_cfg.runtime.output_dir, list(hydra_cfg.overrides.task))
    return metrics.get("eval/success_rate", float("nan"))


if __name__ == "__main__":
    main()
