"""A run's checkpoint: its file format, and rebuilding what the run trained from it.

A checkpoint is one ``torch.save`` dict: ``format``, ``version``, the resolved ``config``,
the algorithm's state (networks, optimisers, update count), the loop's ``counters`` and
the ``rng`` states; it is written atomically (temp file + rename) and read with errors that
name the file, and an older version is brought to today's by :mod:`mammrl.agents.migration`.
The replay buffer, which can be large, goes to its own file beside it.

Training (to resume) and the planners (``PolicyPlanner.from_run``) both read run
directories through this module, which sits below both.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded

from mammrl.agents import ALGORITHMS, SAC, TD3, Algorithm, NetworkConfig, make_algorithm
from mammrl.agents.migration import VERSION, migrate
from mammrl.agents.networks import SCENE_BUFFERS, make_deterministic_actor, make_stochastic_actor
from mammrl.envs import EnvConfig
from mammrl.errors import UserError
from mammrl.problem.procedure import CONFIG_KEYS, PAPER
from mammrl.scene import (
    CellScene,
    Scene,
    SceneSpec,
    WorkcellError,
    WorkcellFamily,
    parse_scene_spec,
    scene_from_config,
)
from mammrl.validation import check_device

__all__ = [
    "CheckpointError",
    "build_actor",
    "build_algorithm",
    "checkpoint_path",
    "continue_learner",
    "load_actor_state",
    "load_algorithm_state",
    "load_checkpoint",
    "outside_family",
    "planner_options",
    "restore_actor",
    "save_atomic",
    "save_checkpoint",
    "transfer_weights",
]

FORMAT = "mammrl-checkpoint"
_REQUIRED = ("format", "version", "config", "algorithm", "counters")


class CheckpointError(UserError):
    """A checkpoint file is missing, corrupted, or does not match what it is loaded into."""


def save_atomic(obj: Any, path: Path) -> Path:
    """torch.save to ``path`` so that a crash mid-write leaves any previous file intact."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def save_checkpoint(path: Path, config: dict, algorithm: dict, counters: dict, rng: dict) -> Path:
    state = {
        "format": FORMAT,
        "version": VERSION,
        "config": config,
        "algorithm": algorithm,
        "counters": counters,
        "rng": rng,
    }
    return save_atomic(state, path)


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict:
    """Read a checkpoint; raise :class:`CheckpointError` naming the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    try:
        state = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unpickling failure means a bad file
        raise CheckpointError(
            f"checkpoint {path} is corrupted or not a checkpoint ({type(e).__name__}: {e})"
        ) from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} is not a mammrl checkpoint (no format tag {FORMAT!r})")
    missing = [k for k in _REQUIRED if k not in state]
    if missing:
        raise CheckpointError(f"checkpoint {path} is incomplete: missing {missing}")
    version = state["version"]
    if not (isinstance(version, int) and 1 <= version <= VERSION):
        raise CheckpointError(
            f"checkpoint {path} has format version {version!r}; this mammrl reads versions 1 to {VERSION}"
        )
    return migrate(state)


def checkpoint_path(path: str | Path) -> Path:
    """The checkpoint that a run directory's planners use, or the file itself.

    That is the run's best (``checkpoints/best.pt``: the highest success on training's
    held-out validation queries, which are not the evaluation's), else its last
    (``checkpoints/last.pt``, which ``resume`` continues). Give ``RUN/checkpoints/last.pt``
    to plan with the last one."""
    path = Path(path)
    if path.is_dir():
        best, ckpt = path / "checkpoints" / "best.pt", path / "checkpoints" / "last.pt"
        if best.is_file():
            return best
        if not ckpt.is_file():
            raise CheckpointError(f"run directory {str(path)!r} has no checkpoint (expected {ckpt})")
        return ckpt
    if not path.exists():
        raise CheckpointError(f"no run directory or checkpoint file {str(path)!r}")
    return path


def build_algorithm(cfg: dict, device: str | torch.device) -> tuple[Algorithm, Scene, EnvConfig]:
    """Scene, env config and a freshly initialised algorithm from a resolved config dict."""
    scene, env_cfg, net, spec = _parts(cfg, device)
    algo_kwargs = {k: v for k, v in cfg["algo"].items() if k != "name"}
    return make_algorithm(cfg["algo"]["name"], scene, env_cfg.alpha, spec, net, **algo_kwargs), scene, env_cfg


def _parts(
    cfg: dict, device: str | torch.device, scene: Scene | None = None
) -> tuple[Scene, EnvConfig, NetworkConfig, Bounded]:
    """What an algorithm and its actor alone are both built from: the scene (``scene``, else
    the config's), the env config, the network config and the action spec of a resolved
    config dict."""
    if scene is None:
        scene = scene_from_config(cfg["scene"], device, source=f"config of {cfg['algo']['name']}")
    env_cfg = EnvConfig.from_dict(dict(cfg["env"]))
    spec = Bounded(-1.0, 1.0, shape=(scene.dof,), dtype=scene.dtype, device=scene.device)
    return scene, env_cfg, NetworkConfig(**cfg["network"]), spec


def load_algorithm_state(algo: Algorithm, state: dict, source: Path) -> None:
    try:
        algo.load_state_dict(state["algorithm"])
    except (RuntimeError, KeyError, ValueError) as e:
        raise CheckpointError(
            f"checkpoint {source} does not match the {algo.name} networks it is loaded into "
            f"(different algorithm, network sizes or scene?): {str(e).splitlines()[0]}"
        ) from None


def transfer_weights(algo: Algorithm, state: dict, source: Path) -> int:
    """Load a checkpoint's network weights (actor, critics, value and their targets) into
    ``algo``, an algorithm built for another scene or config; its scene buffers, temperature,
    optimisers and update count stay its own. With ``network.arch=arms`` the checkpoint may
    come from a scene with another number of arms (of the same joints); otherwise every
    weight must have the same shape. Returns the number of tensors loaded."""
    own = algo.loss_module.state_dict()
    keys = [k for k in own if "_network_params." in k and k.rsplit(".", 1)[-1] not in SCENE_BUFFERS]
    algo.loss_module.load_state_dict(_fitted(own, state["algorithm"]["loss_module"], keys, source, algo.name))
    return len(keys)


def continue_learner(algo: Algorithm, state: dict, source: Path) -> int:
    """Carry a checkpoint's learner into ``algo``, built for a curriculum's next scene: every
    tensor of its loss module (weights, target networks, temperature) but the scene buffers
    and the target entropy (the new scene's: it is per action dimension), the states of the
    optimisers both have, and the update count. Returns the number of tensors loaded."""
    own = algo.loss_module.state_dict()
    skip = (*SCENE_BUFFERS, "_target_entropy")
    keys = [k for k in own if k.rsplit(".", 1)[-1] not in skip]
    theirs = state["algorithm"]
    algo.loss_module.load_state_dict(_fitted(own, theirs["loss_module"], keys, source, algo.name))
    for name, optimizer in algo.optimizers.items():
        if name in theirs["optimizers"]:
            optimizer.load_state_dict(theirs["optimizers"][name])
    algo.num_updates = int(theirs["num_updates"])
    return len(keys)


def _fitted(own: dict, theirs: dict, keys: list[str], source: Path, name: str, prefix: str = "") -> dict:
    """``own`` (a state dict) with ``theirs``' tensors at ``keys``, which must be there with
    the same shapes; else a :class:`CheckpointError` naming the first that is not
    (``prefix``: where the keys sit in the checkpoint)."""
    missing = [k for k in keys if k not in theirs]
    shapes = [k for k in keys if k in theirs and theirs[k].shape != own[k].shape]
    if missing or shapes:
        detail = (
            f"missing {prefix + missing[0]!r}"
            if missing
            else f"{prefix + shapes[0]!r} has shape {tuple(theirs[shapes[0]].shape)}, "
            f"expected {tuple(own[shapes[0]].shape)}"
        )
        raise CheckpointError(
            f"the weights of {source} do not fit these {name} networks ({detail}); "
            "only network.arch=arms carries weights to another number of arms, with the same "
            "algorithm and network sizes"
        )
    own.update({k: theirs[k].to(own[k]) for k in keys})
    return own


def planner_options(cfg: Any) -> dict[str, Any]:
    """The learned planner's procedure from a run config's ``eval`` section (a dict or a
    DictConfig); a null key takes the paper's procedure, as the planner's own default does."""
    return PAPER.with_config(cfg.get("eval", None)).as_options(CONFIG_KEYS)


def _actor_builder(name: str):
    """The builder algorithm ``name`` makes its actor with (``mammrl.agents.networks``)."""
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; expected one of {list(ALGORITHMS)}")
    cls = ALGORITHMS[name][0]
    for base, make in ((TD3, make_deterministic_actor), (SAC, make_stochastic_actor)):
        if issubclass(cls, base):
            return make
    raise ValueError(f"algorithm {name!r} has no known actor builder")


def build_actor(
    cfg: dict, device: str | torch.device, scene: Scene | None = None
) -> tuple[TensorDictModuleBase, Scene, EnvConfig]:
    """Scene (``scene``, else the config's), env config and a freshly initialised actor
    network alone from a resolved config dict: what planning needs, without the algorithm's
    critics, losses and optimisers (:func:`build_algorithm` builds the same actor with the
    same builder)."""
    scene, env_cfg, net, spec = _parts(cfg, device, scene)
    return _actor_builder(cfg["algo"]["name"])(scene, env_cfg.alpha, net, spec), scene, env_cfg


#: where the actor's tensors sit in a checkpoint's ``algorithm.loss_module`` state
_ACTOR_PREFIX = "actor_network_params."


def load_actor_state(
    actor: TensorDictModuleBase, state: dict, source: Path, name: str, transfer: bool = False
) -> int:
    """Load the actor's weights of a checkpoint (its ``actor_network_params`` in the loss
    module's state) into ``actor``, of algorithm ``name``; critics and optimisers are never
    read. ``transfer``: ``actor`` is for another scene, so its scene buffers stay its own and
    the rest must have the checkpoint's shapes (:func:`transfer_weights`, for the actor
    alone). Returns the number of tensors loaded; raises :class:`CheckpointError` when they
    do not fit."""
    saved = (state.get("algorithm") or {}).get("loss_module") or {}
    theirs = {k[len(_ACTOR_PREFIX) :]: v for k, v in saved.items() if k.startswith(_ACTOR_PREFIX)}
    if not transfer:
        # the loss module also keeps the actor's non-persistent buffers (the arm network's
        # scene buffers), which the actor's own state dict leaves out: copied in place
        buffers = dict(actor.named_buffers())
        extra = {k: v for k, v in theirs.items() if k in buffers and k not in actor.state_dict()}
        try:
            actor.load_state_dict({k: v for k, v in theirs.items() if k not in extra})
            with torch.no_grad():
                for k, v in extra.items():
                    buffers[k].copy_(v)
        except (RuntimeError, KeyError, ValueError) as e:
            raise CheckpointError(
                f"checkpoint {source} does not match the {name} networks it is loaded into "
                f"(different algorithm, network sizes or scene?): {str(e).splitlines()[0]}"
            ) from None
        return len(theirs)
    own = actor.state_dict()
    keys = [k for k in own if k.rsplit(".", 1)[-1] not in SCENE_BUFFERS]
    actor.load_state_dict(_fitted(own, theirs, keys, source, name, _ACTOR_PREFIX))
    return len(keys)


def _check_joints(trained, other, ckpt: Path) -> None:
    """An arm network's weights fit arms of the joint count they were trained on: a
    :class:`CheckpointError` names the other scene's arms that have another count."""
    n = {trained.arm_types[a.type].dof for a in trained.arms}.pop()
    bad = [
        f"{a.name} ({a.type}, {other.arm_types[a.type].dof})"
        for a in other.arms
        if other.arm_types[a.type].dof != n
    ]
    if bad:
        raise CheckpointError(
            f"the weights of {ckpt} are for arms of {n} joints ({trained.arms[0].type}); scene "
            f"{other.name!r} has arms of other joint counts: {', '.join(bad)}"
        )


def _family_problems(cfg: dict, trained: SceneSpec, wanted: SceneSpec, allow_outside: bool) -> list[str]:
    """What puts ``wanted`` outside the family a run trained on (none for a run of one cell):
    a :class:`~mammrl.scene.WorkcellError` listing it, or with ``allow_outside`` the lines."""
    family = _trained_family(cfg, trained)
    if family is None:
        return []
    lines = family.check(wanted, allow_outside=True)
    if lines and not allow_outside:
        raise WorkcellError(
            f"scene {wanted.name!r} is not a cell of the family {family.name!r} these weights trained on:\n  "
            + "\n  ".join(lines)
            + "\n(to plan it anyway, flagged: allow_outside=True, or --allow-outside on the command line)"
        )
    return lines


#: what names a scene to plan with a run's weights: a scene config (a mapping, as ``conf/scene``
#: files read), a scene's name or file, its spec, or the scene itself
SceneArg = dict | str | Path | SceneSpec | Scene


def _wanted(scene: SceneArg) -> tuple[SceneSpec, dict | None, Scene | None]:
    """(spec, config or None, built scene or None) of a :data:`SceneArg`."""
    from omegaconf import DictConfig

    from mammrl.scene import load_scene_config

    if isinstance(scene, Scene):
        return scene.spec, None, scene
    if isinstance(scene, SceneSpec):
        return scene, None, None
    if isinstance(scene, str | Path):
        scene = load_scene_config(scene)
    if not isinstance(scene, dict | DictConfig):
        raise TypeError(
            f"scene={scene!r}: expected a scene config, a scene's name or .yaml path, a SceneSpec or a Scene"
        )
    return parse_scene_spec(scene), scene, None


def _trained_family(cfg: dict, trained: SceneSpec) -> WorkcellFamily | None:
    """The family a run trained on (None: a run of one cell)."""
    if "cell" not in cfg["scene"]:
        return None
    return WorkcellFamily.parse(cfg["scene"]["cell"], trained.arm_types, trained.name)


def _is_family(given: Scene | None, config: dict | None) -> bool:
    """Whether a scene to plan is a family's template (a CellScene, or a config with ``cell:``)."""
    return isinstance(given, CellScene) or (config is not None and "cell" in config)


def _check_same_family(
    family: WorkcellFamily | None, given: Scene | None, config: dict | None, spec: SceneSpec, ckpt: Path
) -> None:
    """A family's template plans with weights trained on that family only."""
    theirs = (
        given.cells.family
        if isinstance(given, CellScene)
        else WorkcellFamily.parse(config["cell"], spec.arm_types, spec.name)
    )
    if family is None or theirs != family:
        what = "one cell" if family is None else f"the family {family.name!r}"
        raise CheckpointError(
            f"scene {spec.name!r} is the family {theirs.name!r}, and the weights of {ckpt} were trained on "
            f"{what}: plan one of its cells (a scene file of it) instead"
        )


def outside_family(path: str | Path, scene: SceneArg) -> list[str] | None:
    """The lines of what puts a scene (a :data:`SceneArg`) outside the family the run at
    ``path`` trained on: [] for a member, None for a run of one cell (it has no family)."""
    cfg = load_checkpoint(checkpoint_path(path))["config"]
    if "cell" not in cfg["scene"]:
        return None
    return _family_problems(cfg, parse_scene_spec(cfg["scene"]), _wanted(scene)[0], True)


def restore_actor(
    path: str | Path,
    device: str | torch.device = "cpu",
    scene: SceneArg | None = None,
    allow_outside: bool = False,
):
    """(actor, scene, env config, planner options from the run's ``eval`` config): the actor
    network alone (:func:`build_actor`, :func:`load_actor_state`), in eval mode.

    ``scene`` (a :data:`SceneArg`: a config, a name or file, a spec or a built scene, which
    is moved to ``device`` and planned on as it is) plans with the run's weights on another
    scene than the one it trained on (for ``network.arch=arms``). A run trained on a family of
    cells refuses a scene outside it, naming what is out of range, unless ``allow_outside``
    (:func:`outside_family` gives those lines)."""
    check_device(device)
    ckpt = checkpoint_path(path)
    state = load_checkpoint(ckpt, map_location=device)
    cfg = state["config"]  # a dict (load_checkpoint's migration makes it one)
    trained = parse_scene_spec(cfg["scene"])
    wanted, wanted_cfg, given = (None, None, None) if scene is None else _wanted(scene)
    family = _trained_family(cfg, trained)
    if wanted is not None and _is_family(given, wanted_cfg):  # a family's template, not one cell
        _check_same_family(family, given, wanted_cfg, wanted, ckpt)
        other = False
    else:  # one cell; a family's run plans even its nominal cell as that cell
        other = wanted is not None and (wanted != trained or family is not None)
    if other and cfg["network"].get("arch") == "arms":
        _check_joints(trained, wanted, ckpt)
    if other:
        _family_problems(cfg, trained, wanted, allow_outside)
    if other and given is None and wanted_cfg is None:  # a spec: its one cell
        given = Scene(wanted, device=device)
    elif given is not None and given.device != torch.device(device):
        given = given.to(device)
    scene_cfg = wanted_cfg if other and wanted_cfg is not None else cfg["scene"]
    actor, built, env_cfg = build_actor({**cfg, "scene": scene_cfg}, device, given)
    load_actor_state(actor, state, ckpt, cfg["algo"]["name"], transfer=other)
    actor.eval()
    return actor, built, env_cfg, planner_options(cfg)
