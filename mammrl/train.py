"""``python -m mammrl.train [overrides]``: train an agent with the Hydra config in conf/.

``resume=RUN`` writes into RUN itself: Hydra's run directory is the resumed run (through the
``mammrl.run_dir`` resolver in conf/config.yaml), so a resume leaves no new directory behind
and does not overwrite the run's ``.hydra/`` record. Bad input (an unknown key, a value out
of range, a missing device, a bad checkpoint, and Hydra's own: an unknown ``scene=``, ``algo=``
or ``preset=`` choice or key) is one line ``error: ...`` and status 2, and the run directory
Hydra made for it is removed again (or, for ``resume=DIR`` on a directory that is not a run,
the empty ``train.log`` Hydra made in it); in a sweep, a failing job writes
``failed.json`` (the error) into its directory for ``mammrl.report`` and fails as usual.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("WANDB_MODE", "offline")

import hydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from hydra.types import RunMode  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

from mammrl.cli import error_status, hydra_command  # noqa: E402
from mammrl.paths import hydra_config_path  # noqa: E402


def _run_dir(resume: str | None, default: str) -> str:
    return str(resume) if resume else default


def _output_subdir(resume: str | None) -> str | None:
    return None if resume else ".hydra"


OmegaConf.register_new_resolver("mammrl.run_dir", _run_dir, replace=True)
OmegaConf.register_new_resolver("mammrl.output_subdir", _output_subdir, replace=True)


@hydra.main(config_path=hydra_config_path(), config_name="config", version_base="1.3")
def app(cfg: DictConfig) -> float:
    """The Hydra app: train one run (or resume it); returns its held-out success for sweepers."""
    from mammrl.training.loop import train

    hydra_cfg = HydraConfig.get()
    run_dir = Path(hydra_cfg.runtime.output_dir)
    try:
        metrics = train(cfg, run_dir, list(hydra_cfg.overrides.task))
    except Exception as e:
        if hydra_cfg.mode == RunMode.MULTIRUN:
            error = {"error": f"{type(e).__name__}: {e}"}
            (run_dir / "failed.json").write_text(json.dumps(error, indent=1))
            raise
        sys.exit(error_status(e, run_dir))
    return metrics.get("eval/success_rate", float("nan"))


#: ``python -m mammrl.train`` and the ``mammrl-train`` script: the app, with Hydra's errors
#: about the command line reported as bad input
main = hydra_command(app)


if __name__ == "__main__":
    sys.exit(main())
