"""Old runs brought to today's checkpoint format, one version at a time.

A checkpoint records the ``version`` of its format. ``STEPS[v - 1]`` takes a checkpoint's
config from version v to v + 1 and its docstring says what changed; :func:`migrate` applies
the steps a checkpoint needs when it is read (:func:`mammrl.agents.checkpoint.load_checkpoint`),
so that everything after reads one format and keeps no notes about what older runs lack.
A step only adds what a run's config lacks, with the value the run had then: a value the run
gives is kept. A key added to ``conf/config.yaml`` without a step here is taken from today's
config when a run resumes (:func:`mammrl.training.loop.resume_config`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from omegaconf import OmegaConf

from mammrl.scene import available_scenes, load_scene_spec, parse_scene_spec

__all__ = ["STEPS", "VERSION", "migrate"]

#: What a version 1 run without the eval section's planner keys was evaluated with: the
#: paper's procedure (one deterministic rollout, no final approach, no exact moves).
_V1_PLANNER = {"attempts": 1, "final_approach": False, "exact_moves": False, "action_noise": None}


def _v1_to_v2(config: dict[str, Any]) -> None:
    """Version 2 writes every key that sets what a run does. A version 1 run may predate:

    - ``algo.target_entropy`` (SAC): the temperature was fixed, so ``None``;
    - the ``eval`` section's planner keys: the run planned with the paper's procedure;
    - joint velocity and acceleration limits in its scene: a run of a shipped scene, with
      that scene's geometry, takes the limits of the shipped scene's arm types (limits are
      not geometry, so the run planned the same paths).
    """
    algo = config.get("algo") or {}
    if algo.get("name") == "sac":
        algo.setdefault("target_entropy", None)
    if isinstance(config.get("eval"), dict):
        for key, value in _V1_PLANNER.items():
            config["eval"].setdefault(key, value)
    scene = config.get("scene")
    if isinstance(scene, dict) and not _declares_limits(scene) and scene.get("name") in available_scenes():
        shipped = load_scene_spec(scene["name"])
        if parse_scene_spec(scene, source="a version 1 run's config") == shipped:
            _add_limits(scene, shipped)


def _declares_limits(node: Any) -> bool:
    """Whether a scene config gives any joint a velocity or acceleration limit."""
    if isinstance(node, dict):
        return any(k in ("velocity", "acceleration") or _declares_limits(v) for k, v in node.items())
    if isinstance(node, list):
        return any(_declares_limits(v) for v in node)
    return False


def _add_limits(scene: dict[str, Any], shipped: Any) -> None:
    """Write the shipped arm types' joint limits into a scene config's arm types."""
    for name, arm_type in (scene.get("arm_types") or {}).items():
        frames = [f for f in shipped.arm_types[name].frames if f.joint is not None]
        joints = [f["joint"] for f in arm_type["frames"] if f.get("joint") is not None]
        for joint, frame in zip(joints, frames, strict=True):
            joint["velocity"], joint["acceleration"] = frame.joint.velocity, frame.joint.acceleration


def _v2_to_v3(config: dict[str, Any]) -> None:
    """Version 3 has ``curriculum``: a version 2 run trained on its own scene alone."""
    config.setdefault("curriculum", [])


#: ``STEPS[v - 1]`` migrates a config of version v in place.
STEPS: tuple[Callable[[dict[str, Any]], None], ...] = (_v1_to_v2, _v2_to_v3)
VERSION = len(STEPS) + 1


def migrate(state: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint dict of any version from 1 to :data:`VERSION`, brought to
    :data:`VERSION` in place (the caller checks the version is one of them)."""
    if not isinstance(state["config"], dict):  # an OmegaConf config, as some runs saved it
        state["config"] = OmegaConf.to_container(state["config"], resolve=True)
    for step in STEPS[state["version"] - 1 :]:
        step(state["config"])
    state["version"] = VERSION
    return state
