"""``make_env``: one entry point for both backends; the Hydra configs feed the same function."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from mammrl.envs.config import EnvConfig
from mammrl.envs.mammdp import MAMEnv
from mammrl.scene import Scene, SceneSpec, load_scene

__all__ = ["BACKENDS", "make_env"]

BACKENDS = ("torch", "dm_control")


def make_env(
    scene: str | Path | SceneSpec | Scene = "dual_arm",
    num_envs: int = 1,
    backend: str = "torch",
    device: torch.device | str | None = None,
    seed: int = 0,
    dtype: torch.dtype = torch.float32,
    config: str = "paper",
    **overrides: Any,
):
    """Build the MAMMDP environment.

    Args:
        scene: a scene name under ``conf/scene``, a path to a scene YAML, a spec or a Scene.
        num_envs: N, the batch of independent episodes (the dm_control backend runs one).
        backend: ``"torch"`` (batched, the default) or ``"dm_control"`` (MuJoCo checks,
            wrapped with TorchRL's ``DMControlWrapper``; the reference).
        device: where the torch backend's tensors live (default: the scene's, else CPU).
        seed: seeds start/goal draws and the transition noise.
        config: the ``conf/env/<config>.yaml`` that gives the defaults (the paper's values).
        **overrides: ``alpha``, ``eta``, ``noise_std``, ``substeps``, ``max_steps``,
            ``exact_check_step``; an unknown keyword is an error that lists the known ones.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {list(BACKENDS)}")
    cfg = EnvConfig.from_file(config, **overrides)
    if isinstance(scene, Scene):
        if device is not None and torch.device(device) != scene.device:
            scene = scene.to(device)
    elif backend == "dm_control":  # the reference: float64 end to end
        scene = load_scene(scene, dtype=torch.float64)
    else:
        scene = load_scene(scene, device=device or "cpu", dtype=dtype)
    if backend == "dm_control":
        if scene.layouts is not None:
            raise ValueError(
                f"the dm_control backend models one fixed workcell; scene {scene.name!r} draws layouts "
                "per episode: use backend='torch', or scene.with_obstacles(layout) for one layout"
            )
        if num_envs != 1:
            raise ValueError(
                f"the dm_control backend steps one episode at a time, got num_envs={num_envs}; "
                "use backend='torch' for batches (or wrap it in torchrl.envs.SerialEnv)"
            )
        from mammrl.envs.dm_task import make_dm_control_env

        return make_dm_control_env(scene, cfg, seed)
    return MAMEnv(scene, num_envs, cfg, seed)
