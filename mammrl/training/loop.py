"""The one training loop that SAC, entropy-free SAC and TD3 share.

collector (batched env, exploration policy) -> episodes written whole into TorchRL's HER
replay (relabelled when sampled) -> algorithm.update -> target updates, with periodic
evaluation on a fixed held-out query set, metrics to ``metrics.csv`` (and wandb), a progress
bar over the run's budget, and atomic checkpoints that ``resume=<run dir>`` continues from
with the same counters, weights, optimisers, replay and random states.

:func:`train` reads top to bottom: resolve the config (resume, finished runs, checks),
build (small ``make_*`` factories), restore, loop.
"""

from __future__ import annotations

import json
import logging
import math
import random
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector
from tqdm.auto import tqdm

from mammrl.agents import Algorithm, HERConfig, HindsightReplay
from mammrl.agents.checkpoint import (
    CheckpointError,
    build_algorithm,
    checkpoint_path,
    continue_learner,
    load_algorithm_state,
    load_checkpoint,
    planner_options,
    save_atomic,
    save_checkpoint,
    transfer_weights,
)
from mammrl.agents.her import FORMAT as REPLAY_FORMAT
from mammrl.envs import EnvConfig, MAMEnv
from mammrl.planners import PAPER_PROCEDURE, PolicyPlanner
from mammrl.planners.moving import TimedPolicyPlanner
from mammrl.planners.prm import DEFAULT_CACHE_DIR
from mammrl.problem import QuerySet, Stream, make_query_set, stream_generator
from mammrl.runtime import tune_malloc
from mammrl.scene import Scene
from mammrl.training.config import LIMITS, SECTIONS, ConfigError, check_config
from mammrl.training.curriculum import stages
from mammrl.training.demos import add_demonstrations
from mammrl.training.logger import RunLogger

__all__ = ["Counters", "evaluate", "load_replay", "train"]

log = logging.getLogger("mammrl.train")


@dataclass
class Counters:
    frames: int = 0
    episodes: int = 0
    updates: int = 0
    elapsed_s: float = 0.0
    next_log: int = 0
    next_eval: int = 0
    next_checkpoint: int = 0
    best_frames: int = -1  # the held-out evaluation that checkpoints/best.pt holds (-1: none yet)
    best_success: float = -1.0
    best_cost: float = math.inf


# --------------------------------------------------------------------------- the config


def _spent(c: Counters | dict) -> dict[str, float]:
    """What each stopping limit counts, so far: limit name -> frames, episodes or seconds."""
    c = c if isinstance(c, dict) else asdict(c)
    return {"max_frames": c["frames"], "max_episodes": c["episodes"], "max_wall_time_s": c["elapsed_s"]}


def reached_limits(train_cfg: Any, c: Counters | dict) -> list[str]:
    """The names of the stopping limits that the counters have reached."""
    spent = _spent(c)
    return [k for k in LIMITS if train_cfg[k] is not None and spent[k] >= train_cfg[k]]


def _named(train_cfg: Any, limits: list[str]) -> str:
    return ", ".join(f"{k}={train_cfg[k]}" for k in limits)


#: Hydra's config groups of conf/config.yaml: a resumed run keeps its choices.
GROUPS = ("scene", "env", "algo", "logger", "preset", "scene_train", "scene_algo", "preset_algo")


def resume_config(
    run_dir: Path, state: dict, overrides: list[str] | tuple[str, ...], defaults: DictConfig | None = None
) -> DictConfig:
    """A run's saved config with the command-line overrides on top.

    The limits are totals over the run. A limit that the run has already reached is lifted
    when the command line sets another one, so ``resume=RUN train.max_frames=4000000``
    continues a run that stopped on its wall time up to 4,000,000 frames; a finished run
    resumed without a new limit is an error, and so is a new limit it has already reached.
    The saved config has been brought to today's checkpoint version (:mod:`mammrl.agents.migration`,
    which fills what older runs lack with the values they ran with); a section it still lacks
    is taken from ``defaults`` (today's config), and so is a key it lacks in one of the
    sections with fixed keys (``SECTIONS``).
    """
    cfg = OmegaConf.create(state["config"])
    reached = reached_limits(cfg.train, state["counters"])  # by the limits the run was saved with
    for key in defaults or {}:
        if key not in cfg and key != "resume":
            cfg[key] = defaults[key]
        elif key in SECTIONS and isinstance(cfg[key], DictConfig):
            for sub in defaults[key]:
                if sub not in cfg[key]:
                    cfg[key][sub] = defaults[key][sub]
    extra = [o.lstrip("+") for o in overrides if not o.lstrip("+~").startswith("resume=")]
    for o in overrides:
        key = o.lstrip("+~").split("=", 1)[0]
        if o.startswith("~"):
            raise ConfigError(f"resume: {o!r} would delete {key!r} from the run's saved config")
        if "." not in key and (key in GROUPS or isinstance(cfg.get(key), DictConfig)):
            raise ConfigError(
                f"resume: {o!r} would replace the whole {key!r} section of the run's saved config "
                f"(a config group cannot change in a resumed run); override its keys instead"
            )
    if extra:
        cfg = OmegaConf.merge(cfg, OmegaConf.from_dotlist(extra))
    counters = state["counters"]
    given = {k for k in LIMITS if any(o.startswith(f"train.{k}=") for o in extra)}
    if reached and not given:
        raise ConfigError(
            f"run {run_dir} is finished ({', '.join(reached)} reached at {counters['frames']} frames, "
            f"{counters['elapsed_s']:.0f} s); to extend it, set a new limit, e.g. "
            f"train.max_frames={2 * counters['frames']} or train.max_wall_time_s=<total seconds>"
        )
    for key in reached:
        if key not in given:
            log.info("resume: lifting train.%s=%s, which the run had reached", key, cfg.train[key])
            cfg.train[key] = None
    still = reached_limits(cfg.train, counters)
    if still:
        raise ConfigError(
            f"run {run_dir} has already reached {_named(cfg.train, still)} ({counters['frames']} frames, "
            f"{counters['episodes']} episodes, {counters['elapsed_s']:.0f} s); give a larger limit"
        )
    return cfg


# --------------------------------------------------------------------------- factories


def make_replay(cfg: DictConfig, env: MAMEnv, device: torch.device) -> HindsightReplay:
    """HER in front of the replay buffer, with its own random stream of the seed."""
    return HindsightReplay(
        env.num_envs,
        env.config.max_steps,
        env.config.goal_tolerance,
        int(cfg.replay.capacity),
        int(cfg.replay.batch_size),
        HERConfig(**cfg.her),
        device,
        stream_generator(int(cfg.seed), Stream.HER, device),
    )


def load_replay(replay: HindsightReplay, path: Path, device: torch.device | str = "cpu") -> None:
    """Load a run's saved replay (``checkpoints/replay.pt``) into ``replay``. A replay saved
    before HER moved to TorchRL's HERReplayBuffer (k relabelled copies stored beside each
    transition) is refused with a :class:`CheckpointError` that says how to go on."""
    try:
        state = torch.load(path, map_location=device, weights_only=False)
    except Exception as e:
        raise CheckpointError(f"{path} could not be read as a saved replay: {e}") from e
    if not isinstance(state, dict) or "buffer" not in state:
        raise CheckpointError(f"{path} is not a saved replay")
    if state.get("format") != REPLAY_FORMAT:
        raise CheckpointError(
            f"{path} holds a replay in the format before TorchRL's HERReplayBuffer (k relabelled "
            f"copies stored per transition), which this version cannot load: delete it to resume "
            f"the run with an empty replay, or start the run fresh"
        )
    replay.load_state_dict(state)


def make_eval_queries(cfg: DictConfig, scene: Scene, env_cfg: EnvConfig) -> QuerySet:
    """The held-out queries: ``eval.query_file``, or the validation stream of the seed (apart
    from the evaluation's, since these pick the run's best checkpoint)."""
    if cfg.eval.query_file:
        return QuerySet.load(cfg.eval.query_file, scene, env_cfg.goal_tolerance)
    return make_query_set(
        scene,
        int(cfg.eval.num_queries),
        int(cfg.seed),
        env_cfg.goal_tolerance,
        per_layout=int(cfg.eval.queries_per_layout),
        validation=True,
    )


def make_eval_planner(
    cfg: DictConfig, algo: Algorithm, scene: Scene, env_cfg: EnvConfig
) -> PolicyPlanner | TimedPolicyPlanner:
    noise = cfg.eval.noise_std
    eval_env_cfg = env_cfg if noise is None else env_cfg.replace(noise_std=float(noise))
    kind = TimedPolicyPlanner if scene.has_motion else PolicyPlanner
    return kind(algo.actor, scene, eval_env_cfg, seed=int(cfg.seed), **planner_options(cfg))


def make_collector(cfg: DictConfig, env: MAMEnv, algo: Algorithm, c: Counters, device) -> Collector:
    return Collector(
        env,
        algo.exploration_policy,
        frames_per_batch=int(cfg.collector.frames_per_batch),
        total_frames=-1,
        init_random_frames=max(0, int(cfg.collector.init_random_frames) - c.frames),
        device=device,
        auto_register_policy_transforms=False,
    )


def _rng_state(env: MAMEnv, replay: HindsightReplay) -> dict[str, Any]:
    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),  # noqa: NPY002
        "python": random.getstate(),
        "env": env._generator.get_state(),
        "her": replay.generator.get_state(),
    }


def _set_rng_state(state: dict[str, Any], env: MAMEnv, replay: HindsightReplay) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])  # noqa: NPY002
    random.setstate(state["python"])
    env._generator.set_state(state["env"])
    replay.generator.set_state(state["her"])


def _json_safe(value: Any) -> Any:
    """NaN and inf as null, so that done.json is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    return value


# --------------------------------------------------------------------------- the loop's parts


def evaluate(planner: PolicyPlanner, queries: QuerySet) -> dict[str, float]:
    """Plan the held-out queries: success rate and mean path cost (rad, over successes) of the
    planner as configured (``eval.attempts``, ``eval.final_approach``, ``eval.exact_moves``),
    and, when that is not the paper's procedure, of the deterministic rollout alone
    (``eval/success_rate_deterministic``). Among moving obstacles: success, cost, the plans'
    mean duration and the share of queries that ended with the arm hit."""
    if queries.phase is not None:
        return _evaluate_timed(planner, queries)
    result = planner.plan(queries.start, queries.goal, queries.obstacles)
    cost = result.cost[result.success]
    metrics = {
        "eval/success_rate": result.success_rate,
        "eval/path_cost": float(cost.mean()) if len(cost) else float("nan"),
        "eval/time_s": result.time_s,
    }
    if not planner.follows_paper:
        with planner.configured(**PAPER_PROCEDURE):
            det = planner.plan(queries.start, queries.goal, queries.obstacles)
        det_cost = det.cost[det.success]
        metrics["eval/success_rate_deterministic"] = det.success_rate
        metrics["eval/path_cost_deterministic"] = float(det_cost.mean()) if len(det_cost) else float("nan")
    return metrics


def _evaluate_timed(planner: TimedPolicyPlanner, queries: QuerySet) -> dict[str, float]:
    result = planner.plan(queries.start, queries.goal, queries.obstacles, phase=queries.phase)
    ok = result.success
    return {
        "eval/success_rate": result.success_rate,
        "eval/path_cost": float(result.cost[ok].mean()) if ok.any() else float("nan"),
        "eval/duration_s": float(result.duration[ok].mean()) if ok.any() else float("nan"),
        "eval/collided": float(np.mean(result.collided)),
        "eval/time_s": result.time_s,
    }


def _is_best(metrics: dict[str, float], c: Counters) -> bool:
    """Whether a held-out evaluation beats the run's best so far: a higher success rate, or
    the same with a lower mean path cost. The counters then hold it."""
    success, cost = metrics["eval/success_rate"], metrics["eval/path_cost"]
    cost = math.inf if math.isnan(cost) else cost
    if success > c.best_success or (success == c.best_success and cost < c.best_cost):
        c.best_frames, c.best_success, c.best_cost = c.frames, success, cost
        return True
    return False


def _update(algo: Algorithm, replay: HindsightReplay, c: Counters, cfg: DictConfig, losses: dict) -> None:
    """Catch the update count up with ``train.utd_ratio`` updates per collected frame; the
    critics alone for the run's first ``train.actor_warmup_frames`` frames."""
    utd = float(cfg.train.utd_ratio)
    if len(replay) < int(cfg.replay.batch_size):
        return
    actor = c.frames > int(cfg.train.actor_warmup_frames)
    for _ in range(max(0, int(c.frames * utd) - c.updates)):
        for k, v in algo.update(replay.sample(), actor=actor).items():
            losses.setdefault(k, []).append(v)
    c.updates = max(c.updates, int(c.frames * utd))


def _window_metrics(window: list[dict[str, torch.Tensor]]) -> dict[str, float]:
    if not window:
        return {}
    cat = {k: torch.cat([w[k].float().reshape(-1).cpu() for w in window]) for k in window[0]}
    return {
        "train/success_ratio": cat["success"].mean().item(),
        "train/episode_reward": cat["reward"].mean().item(),
        "train/episode_length": cat["length"].mean().item(),
        "train/path_length": cat["path_length"].mean().item(),
        "train/episodes_in_window": float(len(cat["success"])),
    }


class Progress:
    """A progress bar over the run's budget: the fraction of the limit that is nearest to
    being reached (wall time, frames or episodes), with the latest training and held-out
    success in its postfix."""

    def __init__(self, train_cfg: Any, c: Counters):
        self.limits = {k: train_cfg[k] for k in LIMITS if train_cfg[k] is not None}
        self.bar = tqdm(
            total=100.0,
            unit="%",
            dynamic_ncols=True,
            disable=None,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}{postfix}]",
        )
        self.postfix: dict[str, str] = {}
        self.update(c)

    def fraction(self, c: Counters) -> tuple[float, str]:
        spent = _spent(c)
        return max((min(spent[k] / v, 1.0), f"{k}={v}") for k, v in self.limits.items())

    def update(self, c: Counters, **postfix: float) -> None:
        frac, limit = self.fraction(c)
        self.bar.set_description_str(f"train to {limit}", refresh=False)
        self.postfix.update({k: f"{v:.2f}" for k, v in postfix.items() if not math.isnan(v)})
        self.bar.set_postfix_str(
            ", ".join([f"frames={c.frames}", *(f"{k}={v}" for k, v in self.postfix.items())])
        )
        self.bar.update(100.0 * frac - self.bar.n)

    def close(self) -> None:
        self.bar.close()


# --------------------------------------------------------------------------- train


def _train_stages(cfg: DictConfig, run_dir: Path) -> tuple[Path | None, float]:
    """Train the curriculum's stages in turn (:mod:`mammrl.training.curriculum`), each checked
    before the first one runs: a finished stage is kept, an unfinished one resumed. Returns
    the last stage's run directory (None without a curriculum) and their wall time (s)."""
    previous, seconds = None, 0.0
    for stage in stages(cfg, run_dir):
        config, done = stage.config, (stage.run_dir / "done.json").is_file()
        if (stage.run_dir / "checkpoints" / "last.pt").is_file() and not done:
            config = config.copy()
            config.resume, config.init_from = str(stage.run_dir), None
        log.info("curriculum: stage %s", stage.run_dir.name)
        train(config, stage.run_dir, learner_from=previous)
        seconds += json.loads((stage.run_dir / "done.json").read_text())["counters"]["elapsed_s"]
        previous = stage.run_dir
    return previous, seconds


def train(
    cfg: DictConfig,
    run_dir: Path,
    overrides: list[str] | tuple[str, ...] = (),
    learner_from: Path | None = None,
) -> dict[str, float]:
    """Run (or resume) training; returns the last evaluation's metrics.

    With ``cfg.resume`` set to a run directory, the run's saved config is used, with the
    command-line ``overrides`` (other than ``resume``) applied on top (:func:`resume_config`).
    A fresh run trains its curriculum's stages first and continues their learner
    (``learner_from``: the run whose learner a curriculum stage continues).
    Nothing is written before the config is checked and any checkpoint has loaded.
    """
    tune_malloc()
    run_dir, state = Path(run_dir), None
    if cfg.get("resume") and cfg.get("init_from"):
        raise ConfigError("give resume (continue a run) or init_from (start from its weights), not both")
    if cfg.get("resume"):
        run_dir = Path(cfg.resume)
        state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
        cfg = resume_config(run_dir, state, overrides, defaults=cfg)
        log.info("resuming %s at %d frames", run_dir, state["counters"]["frames"])
    elif (run_dir / "done.json").is_file():  # a finished run (a sweep job rerun): keep it
        log.info("%s is finished (done.json); skipping", run_dir)
        return json.loads((run_dir / "done.json").read_text())["eval"]
    check_config(cfg)
    staged_s = 0.0
    if state is None:
        previous, staged_s = _train_stages(cfg, run_dir)
        learner_from = previous or learner_from
    config = OmegaConf.to_container(cfg, resolve=True)
    setup_t0 = time.perf_counter()  # building, demonstrations, compiling: part of the run's wall time

    seed, device = int(cfg.seed), torch.device(cfg.device)
    torch.manual_seed(seed)
    np.random.seed(seed)  # noqa: NPY002 - seeds third-party code that uses the global state
    random.seed(seed)
    algo, scene, env_cfg = build_algorithm(config, device)
    env = MAMEnv(scene, int(cfg.collector.num_envs), env_cfg, seed)
    replay = make_replay(cfg, env, device)
    queries = make_eval_queries(cfg, scene, env_cfg)
    planner = make_eval_planner(cfg, algo, scene, env_cfg)
    ckpt_dir, c = run_dir / "checkpoints", Counters()
    if state is not None:
        load_algorithm_state(algo, state, ckpt_dir / "last.pt")
        c = Counters(**state["counters"])
        if (ckpt_dir / "replay.pt").is_file():
            load_replay(replay, ckpt_dir / "replay.pt", device)
        _set_rng_state(state["rng"], env, replay)
    else:
        c.elapsed_s = staged_s  # the curriculum's stages count in the run's wall time
        if learner_from is not None:  # a curriculum's next stage: the learner goes on
            source = Path(learner_from) / "checkpoints" / "last.pt"  # the learner as the stage left it
            n = continue_learner(algo, load_checkpoint(source, map_location=device), source)
            log.info("continued the learner of %s (%d tensors)", source, n)
        elif cfg.get("init_from"):  # weights only: fresh optimisers, temperature, counters, replay
            source = checkpoint_path(cfg.init_from)
            n = transfer_weights(algo, load_checkpoint(source, map_location=device), source)
            log.info("started from the weights of %s (%d tensors)", source, n)
        demos, t0 = dict(cfg.demos), time.perf_counter()
        episodes, shortcut = demos.pop("episodes"), demos.pop("shortcut")
        n = add_demonstrations(replay, scene, env_cfg, episodes, seed, demos, DEFAULT_CACHE_DIR, shortcut)
        if n:
            took = time.perf_counter() - t0
            log.info(
                "wrote %d %s demonstrations into the replay (%d transitions) in %.0f s",
                n,
                "scripted timed-MDP" if scene.has_motion else "RRT-Connect" if scene.layouts else "PRM",
                len(replay),
                took,
            )
    if cfg.train.compile:
        algo.compile()
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))

    collector = make_collector(cfg, env, algo, c, device)
    logger = RunLogger(run_dir, dict(cfg.logger), config, f"{cfg.algo.name}-{cfg.scene.name}-seed{seed}")
    c.elapsed_s += time.perf_counter() - setup_t0  # so that a budget is the command's time, setup included
    progress = Progress(cfg.train, c)
    window, losses, eval_metrics = [], {}, {}
    last = {"frames": c.frames, "time": time.perf_counter(), "updates": c.updates}
    start_time, start_elapsed = time.perf_counter(), c.elapsed_s
    try:
        for batch in collector:
            c.frames += batch.numel()
            finished = replay.extend(batch)  # the episodes that ended in this batch
            window += finished
            c.episodes += sum(len(f["success"]) for f in finished)
            _update(algo, replay, c, cfg, losses)
            collector.update_policy_weights_()
            c.elapsed_s = start_elapsed + time.perf_counter() - start_time
            if c.frames >= c.next_log:
                metrics = _log_window(logger, c, window, losses, last)
                progress.update(c, success=metrics.get("train/success_ratio", math.nan))
                window, losses = [], {}
                c.next_log = c.frames + int(cfg.train.log_every_frames)
            stop = reached_limits(cfg.train, c)
            if c.frames >= c.next_eval or stop:
                eval_metrics = evaluate(planner, queries)
                logger.log(eval_metrics, c.frames, c.episodes, c.updates, c.elapsed_s)
                log.info("frames %d: eval %s", c.frames, eval_metrics)
                c.next_eval = c.frames + int(cfg.eval.every_frames)
                if _is_best(eval_metrics, c):  # what the run's planners use (checkpoint_path)
                    save_checkpoint(
                        ckpt_dir / "best.pt", config, algo.state_dict(), asdict(c), _rng_state(env, replay)
                    )
            if c.frames >= c.next_checkpoint or stop:
                c.next_checkpoint = c.frames + int(cfg.checkpoint.every_frames)
                if cfg.checkpoint.save_replay:
                    save_atomic(replay.state_dict(), ckpt_dir / "replay.pt")
                save_checkpoint(
                    ckpt_dir / "last.pt", config, algo.state_dict(), asdict(c), _rng_state(env, replay)
                )
            progress.update(c, held_out=eval_metrics.get("eval/success_rate", math.nan))
            if stop:
                log.info("stopping: %s", _named(cfg.train, stop))
                done = {"reason": _named(cfg.train, stop), "counters": asdict(c), "eval": eval_metrics}
                done["best"] = {
                    "frames": c.best_frames,
                    "success_rate": c.best_success,
                    "path_cost": c.best_cost,
                }
                (run_dir / "done.json").write_text(json.dumps(_json_safe(done), indent=1, allow_nan=False))
                (run_dir / "failed.json").unlink(missing_ok=True)  # an earlier attempt's
                break
    finally:
        progress.close()
        collector.shutdown()
        logger.close()
    return eval_metrics


def _log_window(logger: RunLogger, c: Counters, window: list, losses: dict, last: dict) -> dict[str, float]:
    """Log the episodes and losses since the last log point, with throughput; returns them."""
    now = time.perf_counter()
    metrics = _window_metrics(window)
    metrics.update({k: float(np.mean(v)) for k, v in losses.items()})
    metrics["time/fps"] = (c.frames - last["frames"]) / max(now - last["time"], 1e-9)
    metrics["time/updates_per_s"] = (c.updates - last["updates"]) / max(now - last["time"], 1e-9)
    metrics["time/elapsed_s"] = c.elapsed_s
    logger.log(metrics, c.frames, c.episodes, c.updates, c.elapsed_s)
    last.update(frames=c.frames, time=now, updates=c.updates)
    return metrics
