"""Rebuild what a run trained from its saved config and checkpoint."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf

from mammrl.agents import Algorithm, NetworkConfig, make_algorithm
from mammrl.envs import EnvConfig
from mammrl.scene import Scene, load_scene, parse_scene_spec
from mammrl.training.checkpoint import CheckpointError, load_checkpoint

__all__ = ["build_algorithm", "checkpoint_path", "restore_actor"]


def checkpoint_path(path: str | Path) -> Path:
    """A run directory's last checkpoint, or the file itself."""
    path = Path(path)
    if path.is_dir():
        ckpt = path / "checkpoints" / "last.pt"
        if not ckpt.is_file():
            raise CheckpointError(f"run directory {str(path)!r} has no checkpoint (expected {ckpt})")
        return ckpt
    return path


def build_algorithm(cfg: dict, device: str | torch.device) -> tuple[Algorithm, Scene, EnvConfig]:
    """Scene, env config and a freshly initialised algorithm from a resolved config dict."""
    scene = load_scene(
        parse_scene_spec(cfg["scene"], source=f"config of {cfg['algo']['name']}"), device=device
    )
    env_cfg = EnvConfig.from_dict(dict(cfg["env"]))
    algo_kwargs = {k: v for k, v in cfg["algo"].items() if k != "name"}
    net = NetworkConfig(**cfg["network"])
    from torchrl.data import Bounded

    spec = Bounded(-1.0, 1.0, shape=(scene.dof,), dtype=scene.dtype, device=scene.device)
    return make_algorithm(cfg["algo"]["name"], scene, env_cfg.alpha, spec, net, **algo_kwargs), scene, env_cfg


def load_algorithm_state(algo: Algorithm, state: dict, source: Path) -> None:
    try:
        algo.load_state_dict(state["algorithm"])
    except (RuntimeError, KeyError, ValueError) as e:
        raise CheckpointError(
            f"checkpoint {source} does not match the {algo.name} networks it is loaded into "
            f"(different algorithm, network sizes or scene?): {str(e).splitlines()[0]}"
        ) from None


def planner_options(cfg: Any) -> dict[str, Any]:
    """The learned planner's procedure from a run config's ``eval`` section (a dict or a
    DictConfig); keys a run predates take the paper's procedure."""
    ev = cfg.get("eval", None) or {}
    return {
        "attempts": int(ev.get("attempts", 1) or 1),
        "final_approach": bool(ev.get("final_approach", False)),
        "exact_moves": bool(ev.get("exact_moves", False)),
    }


def restore_actor(path: str | Path, device: str | torch.device = "cpu"):
    """(actor, scene, env config, planner options from the run's ``eval`` config)."""
    ckpt = checkpoint_path(path)
    state = load_checkpoint(ckpt, map_location=device)
    cfg = state["config"]
    if not isinstance(cfg, dict):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    algo, scene, env_cfg = build_algorithm(cfg, device)
    load_algorithm_state(algo, state, ckpt)
    algo.actor.eval()
    return algo.actor, scene, env_cfg, planner_options(cfg)
