"""The one training loop that SAC, entropy-free SAC and TD3 share.

collector (batched env, exploration policy) -> HER writer -> replay -> algorithm.update
-> target updates, with periodic deterministic evaluation on a fixed held-out query set,
metrics to ``metrics.csv`` (and wandb), a progress bar, and atomic checkpoints that
``resume=<run dir>`` continues from with the same counters, weights, optimisers, replay
and random states.
"""

from __future__ import annotations

import json
import logging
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

from mammrl.agents import HERConfig, HindsightReplay
from mammrl.envs import MAMEnv, QuerySet, make_query_set
from mammrl.envs.sampling import stream_generator
from mammrl.planners import PAPER_PROCEDURE, PolicyPlanner
from mammrl.runtime import tune_malloc
from mammrl.training.checkpoint import load_checkpoint, save_atomic, save_checkpoint
from mammrl.training.logger import RunLogger
from mammrl.training.restore import build_algorithm, load_algorithm_state, planner_options

__all__ = ["Counters", "train"]

log = logging.getLogger("mammrl.train")
HER_STREAM = 2


@dataclass
class Counters:
    frames: int = 0
    episodes: int = 0
    updates: int = 0
    elapsed_s: float = 0.0
    next_log: int = 0
    next_eval: int = 0
    next_checkpoint: int = 0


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


def _stop_reason(cfg: DictConfig, c: Counters) -> str | None:
    t = cfg.train
    if t.max_frames is not None and c.frames >= t.max_frames:
        return f"max_frames={t.max_frames}"
    if t.max_episodes is not None and c.episodes >= t.max_episodes:
        return f"max_episodes={t.max_episodes}"
    if t.max_wall_time_s is not None and c.elapsed_s >= t.max_wall_time_s:
        return f"max_wall_time_s={t.max_wall_time_s}"
    return None


def evaluate(planner: PolicyPlanner, queries: QuerySet) -> dict[str, float]:
    """Plan the held-out queries: success rate and mean path cost (rad, over successes) of the
    planner as configured (``eval.attempts``, ``eval.final_approach``, ``eval.exact_moves``),
    and, when that is not the paper's procedure, of the deterministic rollout alone
    (``eval/success_rate_deterministic``)."""
    result = planner.plan(queries.start, queries.goal)
    cost = result.cost[result.success]
    metrics = {
        "eval/success_rate": result.success_rate,
        "eval/path_cost": float(cost.mean()) if len(cost) else float("nan"),
        "eval/time_s": result.time_s,
    }
    if not planner.follows_paper:
        with planner.configured(**PAPER_PROCEDURE):
            det = planner.plan(queries.start, queries.goal)
        det_cost = det.cost[det.success]
        metrics["eval/success_rate_deterministic"] = det.success_rate
        metrics["eval/path_cost_deterministic"] = float(det_cost.mean()) if len(det_cost) else float("nan")
    return metrics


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
        stream_generator(int(cfg.seed), HER_STREAM, device),
    )


def make_eval_queries(cfg: DictConfig, scene, env_cfg) -> QuerySet:
    """The held-out queries: ``eval.query_file``, or the evaluation stream of the seed."""
    if cfg.eval.query_file:
        return QuerySet.load(cfg.eval.query_file, scene, env_cfg.goal_tolerance)
    return make_query_set(scene, int(cfg.eval.num_queries), int(cfg.seed), env_cfg.goal_tolerance)


def make_eval_planner(cfg: DictConfig, algo, scene, env_cfg) -> PolicyPlanner:
    noise = cfg.eval.noise_std
    eval_env_cfg = env_cfg if noise is None else env_cfg.replace(noise_std=float(noise))
    return PolicyPlanner(algo.actor, scene, eval_env_cfg, seed=int(cfg.seed), **planner_options(cfg))


def train(cfg: DictConfig, run_dir: Path, overrides: list[str] | tuple[str, ...] = ()) -> dict[str, float]:
    """Run (or resume) training; returns the last evaluation's metrics.

    With ``cfg.resume`` set to a run directory, the run's saved config is used, with the
    command-line ``overrides`` (other than ``resume``) applied on top, e.g. to raise
    ``train.max_frames`` of a finished run.
    """
    tune_malloc()
    run_dir = Path(run_dir)
    done_file = run_dir / "done.json"
    if done_file.is_file() and not cfg.get("resume"):
        # a finished run (e.g. a sweep job being rerun): keep it, do not train again
        log.info("%s is finished (%s); skipping", run_dir, done_file.name)
        return json.loads(done_file.read_text())["eval"]
    ckpt_dir = run_dir / "checkpoints"
    resume_state = None
    if cfg.get("resume"):
        run_dir = Path(cfg.resume)
        ckpt_dir = run_dir / "checkpoints"
        resume_state = load_checkpoint(ckpt_dir / "last.pt")
        cfg = OmegaConf.create(resume_state["config"])
        extra = [o for o in overrides if not o.lstrip("+~").startswith("resume=")]
        if extra:
            cfg = OmegaConf.merge(cfg, OmegaConf.from_dotlist([o.lstrip("+") for o in extra]))
        log.info("resuming %s at %d frames", run_dir, resume_state["counters"]["frames"])
    run_dir.mkdir(parents=True, exist_ok=True)
    config = OmegaConf.to_container(cfg, resolve=True)
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))

    seed, device = int(cfg.seed), torch.device(cfg.device)
    torch.manual_seed(seed)
    np.random.seed(seed)  # noqa: NPY002 - seeds third-party code that uses the global state
    random.seed(seed)

    algo, scene, env_cfg = build_algorithm(config, device)
    if cfg.train.get("compile", False):
        algo.compile()
    env = MAMEnv(scene, int(cfg.collector.num_envs), env_cfg, seed)
    replay = make_replay(cfg, env, device)
    queries = make_eval_queries(cfg, scene, env_cfg)
    planner = make_eval_planner(cfg, algo, scene, env_cfg)

    c = Counters()
    if resume_state is not None:
        load_algorithm_state(algo, resume_state, ckpt_dir / "last.pt")
        c = Counters(**resume_state["counters"])
        replay_file = ckpt_dir / "replay.pt"
        if replay_file.is_file():
            replay.load_state_dict(torch.load(replay_file, map_location=device, weights_only=False))
        _set_rng_state(resume_state["rng"], env, replay)

    def checkpoint() -> None:
        if cfg.checkpoint.save_replay:
            save_atomic(replay.state_dict(), ckpt_dir / "replay.pt")
        save_checkpoint(ckpt_dir / "last.pt", config, algo.state_dict(), asdict(c), _rng_state(env, replay))

    frames_per_batch = int(cfg.collector.frames_per_batch)
    if frames_per_batch % env.num_envs:
        raise ValueError(
            f"collector.frames_per_batch={frames_per_batch} must be a multiple of num_envs={env.num_envs}"
        )
    collector = Collector(
        env,
        algo.exploration_policy,
        frames_per_batch=frames_per_batch,
        total_frames=-1,
        init_random_frames=max(0, int(cfg.collector.init_random_frames) - c.frames),
        device=device,
        auto_register_policy_transforms=False,
    )
    exp_name = f"{cfg.algo.name}-{cfg.scene.name}-seed{seed}"
    logger = RunLogger(run_dir, dict(cfg.logger), config, exp_name)
    bar = tqdm(total=cfg.train.max_frames, initial=c.frames, unit="frame", dynamic_ncols=True, disable=None)

    window: list[dict[str, torch.Tensor]] = []
    losses: dict[str, list[float]] = {}
    last = {"frames": c.frames, "time": time.perf_counter(), "updates": c.updates}
    start_time, start_elapsed = time.perf_counter(), c.elapsed_s
    eval_metrics: dict[str, float] = {}
    utd, batch_size = float(cfg.train.utd_ratio), int(cfg.replay.batch_size)
    try:
        for batch in collector:
            c.frames += batch.numel()
            finished = replay.extend(batch)
            window += finished
            c.episodes += sum(len(f["success"]) for f in finished)
            if len(replay) >= batch_size:
                n = int(c.frames * utd) - c.updates
                for _ in range(max(0, n)):
                    for k, v in algo.update(replay.sample()).items():
                        losses.setdefault(k, []).append(v)
                c.updates = max(c.updates, int(c.frames * utd))
            collector.update_policy_weights_()
            c.elapsed_s = start_elapsed + time.perf_counter() - start_time
            bar.update(batch.numel())

            if c.frames >= c.next_log:
                now = time.perf_counter()
                metrics = _window_metrics(window)
                metrics.update({k: float(np.mean(v)) for k, v in losses.items()})
                metrics["time/fps"] = (c.frames - last["frames"]) / max(now - last["time"], 1e-9)
                metrics["time/updates_per_s"] = (c.updates - last["updates"]) / max(now - last["time"], 1e-9)
                metrics["time/elapsed_s"] = c.elapsed_s
                logger.log(metrics, c.frames, c.episodes, c.updates, c.elapsed_s)
                bar.set_postfix(
                    success=f"{metrics.get('train/success_ratio', float('nan')):.2f}",
                    fps=f"{metrics['time/fps']:.0f}",
                )
                window, losses = [], {}
                last = {"frames": c.frames, "time": now, "updates": c.updates}
                c.next_log = c.frames + int(cfg.train.log_every_frames)
            stop = _stop_reason(cfg, c)
            if c.frames >= c.next_eval or stop:
                eval_metrics = evaluate(planner, queries)
                logger.log(eval_metrics, c.frames, c.episodes, c.updates, c.elapsed_s)
                log.info("frames %d: eval %s", c.frames, eval_metrics)
                c.next_eval = c.frames + int(cfg.eval.every_frames)
            if c.frames >= c.next_checkpoint or stop:
                c.next_checkpoint = c.frames + int(cfg.checkpoint.every_frames)
                checkpoint()
            if stop:
                log.info("stopping: %s", stop)
                done = {"reason": stop, "counters": asdict(c), "eval": eval_metrics}
                (run_dir / "done.json").write_text(json.dumps(done, indent=1))
                break
    finally:
        bar.close()
        collector.shutdown()
        logger.close()
    return eval_metrics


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
