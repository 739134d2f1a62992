"""A run's curriculum: earlier stages on other scenes, one learner carried through them.

``curriculum: [{scene: triple_arm, max_wall_time_s: 1200, overrides: [demos.episodes=2000]}]``
trains the run's learner on each stage's scene first, then on the run's own scene. A stage
is a run of its own in ``<run>/curriculum/<i>-<scene>`` with the run's config, the stage's
scene, its stopping limits instead of the run's and its ``overrides`` (``key=value`` strings on
keys the stage's config has, list items by index: ``scene.obstacles.0.center=[0.02, 0, 0.5]``
moves the stage scene's first obstacle; a mapping merges into the key's); the
first stage starts from ``init_from`` when the run gives one, each later stage and the run
itself continue the previous stage's learner (:func:`~mammrl.agents.checkpoint.continue_learner`:
weights, temperature, optimisers). Only ``network.arch=arms`` carries a learner to another
number of arms. The stages' wall time counts in the run's ``train.max_wall_time_s``, so a
budget covers the whole curriculum. A finished stage is skipped and an unfinished one
resumed when the run is started again.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from mammrl.scene import SceneError, load_scene_config
from mammrl.training.config import LIMITS, ConfigError, check_config

__all__ = ["Stage", "stages"]

_KEYS = ("scene", *LIMITS, "overrides")


@dataclass(frozen=True)
class Stage:
    """One stage: where it runs and its whole config."""

    run_dir: Path
    config: DictConfig


def _stage_entry(i: int, entry: Any) -> dict[str, Any]:
    where = f"curriculum[{i}]"
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}={entry!r} is invalid; expected a mapping with keys {list(_KEYS)}")
    for key in entry:
        if key not in _KEYS:
            raise ConfigError(f"unknown config key {where}.{key!r} (known keys: {list(_KEYS)})")
    if not isinstance(entry.get("scene"), str):
        scene = entry.get("scene")
        raise ConfigError(f"{where}.scene={scene!r} is invalid; expected a scene name or a .yaml path")
    if all(entry.get(k) is None for k in LIMITS):
        raise ConfigError(f"{where} sets none of {list(LIMITS)}: the stage would never stop")
    overrides = entry.get("overrides") or []
    if not (isinstance(overrides, list) and all(isinstance(o, str) and "=" in o for o in overrides)):
        raise ConfigError(f"{where}.overrides={overrides!r} is invalid; expected a list of key=value strings")
    return entry


_ABSENT = object()


def _override(config: DictConfig, override: str, where: str) -> None:
    """Set one ``key=value`` of a stage's overrides (the value parsed as a dotlist's) on a key
    its config has, list items by index; a :class:`ConfigError` naming a key it does not have."""
    key, raw = override.split("=", 1)
    try:
        found = OmegaConf.select(config, key, default=_ABSENT) is not _ABSENT
    except OmegaConfBaseException:  # e.g. a list indexed by a name
        found = False
    if not found:
        raise ConfigError(f"{where}: {override!r} sets {key!r}, which the stage's config does not have")
    OmegaConf.update(config, key, OmegaConf.from_dotlist([f"value={raw}"])["value"], merge=True)


def stages(cfg: DictConfig, run_dir: Path) -> list[Stage]:
    """The checked stages of ``cfg.curriculum`` (resolved), in order, for a config that
    :func:`~mammrl.training.config.check_config` passed (a list); a :class:`ConfigError`
    naming the first bad entry, before any stage runs."""
    data = OmegaConf.to_container(cfg, resolve=True)
    out, seconds = [], 0.0
    for i, entry in enumerate(data["curriculum"]):
        entry = _stage_entry(i, entry)
        try:
            scene = load_scene_config(entry["scene"])
        except SceneError as e:
            raise ConfigError(f"curriculum[{i}].scene: {e}") from None
        stage = dict(data, scene=scene, curriculum=[], resume=None)
        stage["init_from"] = data["init_from"] if i == 0 else None
        stage["train"] = dict(data["train"], **{k: entry.get(k) for k in LIMITS})
        stage["eval"] = dict(data["eval"], query_file=None)  # the run's queries are of its own scene
        config = OmegaConf.create(stage)
        for override in entry.get("overrides") or []:
            _override(config, override, f"curriculum[{i}].overrides")
        try:
            check_config(config)
        except ConfigError as e:
            raise ConfigError(f"curriculum[{i}]: {e}") from None
        if config.train.max_wall_time_s is not None:
            seconds += float(config.train.max_wall_time_s)
        out.append(Stage(Path(run_dir) / "curriculum" / f"{i}-{scene['name']}", config))
    total = data["train"]["max_wall_time_s"]
    if out and total is not None and seconds >= total:
        raise ConfigError(
            f"the curriculum's stages take max_wall_time_s={seconds:g} s in all, which leaves nothing of "
            f"the run's train.max_wall_time_s={total:g} for its own scene"
        )
    if out and data["network"]["arch"] != "arms":
        counts = {len(s.config.scene["arms"]) for s in out} | {len(data["scene"]["arms"])}
        if len(counts) > 1:
            raise ConfigError(
                f"the curriculum's scenes have {sorted(counts)} arms: only network.arch=arms carries "
                f"a learner to another number of arms (network.arch={data['network']['arch']!r})"
            )
    return out
