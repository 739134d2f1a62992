"""The training loop end to end with tiny settings: run directory, resume, checkpoints, configs."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.errors import MissingConfigException

from mammrl.agents.checkpoint import CheckpointError, load_checkpoint, save_atomic
from mammrl.paths import conf_dir
from mammrl.planners import PolicyPlanner
from mammrl.training.config import ConfigError
from mammrl.training.loop import train

TINY = [
    "logger=none",
    "network.actor=[32,32]",
    "network.critic=[32,32]",
    "collector.num_envs=8",
    "collector.frames_per_batch=64",
    "collector.init_random_frames=64",
    "replay.batch_size=32",
    "replay.capacity=20000",
    "train.max_frames=512",
    "train.max_wall_time_s=null",
    "train.utd_ratio=0.25",
    "train.log_every_frames=128",
    "eval.num_queries=16",
    "eval.every_frames=256",
    "checkpoint.every_frames=256",
    "env.max_steps=20",
    "train.compile=false",
]


def config(*overrides, tiny=True):
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return compose("config", overrides=[*(TINY if tiny else []), *overrides])


def read_metrics(run_dir: Path) -> list[dict]:
    with open(run_dir / "metrics.csv") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """One tiny run trained to 128 frames, shared: tests that change it take a copy."""
    run = tmp_path_factory.mktemp("finished") / "run"
    train(config("train.max_frames=128"), run)
    return run


@pytest.fixture
def run_copy(finished_run, tmp_path) -> Path:
    """A private copy of the shared finished run."""
    import shutil

    return Path(shutil.copytree(finished_run, tmp_path / "run"))


def _mixed_queries(path: Path) -> Path:
    """16 held-out queries: 8 whose goal is a visible 0.1 rad away (the final approach solves
    them in one step, whatever the policy) and 8 drawn like the evaluation's."""
    from mammrl.envs import EnvConfig, make_query_set
    from mammrl.scene import load_scene

    scene, tol = load_scene("dual_arm"), EnvConfig.from_file().goal_tolerance
    qs = make_query_set(scene, 64, seed=0, min_distance=tol)
    direction = torch.nn.functional.normalize(
        torch.randn(64, 6, generator=torch.Generator().manual_seed(1)), dim=-1
    )
    near = qs.start + 0.1 * direction
    ok = (scene.is_valid(near) & scene.segment_valid(qs.start, near, 0.01)).nonzero().flatten()[:8]
    assert len(ok) == 8
    np.savez(path, start=torch.cat([qs.start[ok], qs.start[-8:]]), goal=torch.cat([near[ok], qs.goal[-8:]]))
    return path


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory):
    """A tiny SAC run on mixed held-out queries, and the algorithm object it trained."""
    import mammrl.training.loop as loop

    run_dir = tmp_path_factory.mktemp("sac")
    queries = _mixed_queries(tmp_path_factory.mktemp("queries") / "mixed.npz")
    trained = []
    build = loop.build_algorithm
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(loop, "build_algorithm", lambda *a: trained.append(build(*a)) or trained[-1])
        metrics = train(config("algo=sac", f"eval.query_file={queries}"), run_dir)
    return run_dir, metrics, queries, trained[0][0]


def test_run_directory_holds_config_metrics_and_checkpoints(sac_run):
    run_dir, metrics, queries, _ = sac_run
    assert (run_dir / "config.yaml").is_file()
    rows = read_metrics(run_dir)
    names = {r["metric"] for r in rows}
    expected = ["train/success_ratio", "train/episode_reward", "eval/success_rate", "eval/time_s"]
    expected += ["loss/actor", "loss/qvalue", "loss/value", "time/fps"]
    assert set(expected) <= names
    # the run's last evaluation, recomputed from its saved actor on the same queries
    from mammrl.envs import QuerySet
    from mammrl.training.loop import evaluate

    last_pt = run_dir / "checkpoints" / "last.pt"
    planner = PolicyPlanner.from_run(
        last_pt, fallback=None, shortcut=False
    )  # training's metric: the policy alone
    again = evaluate(planner, QuerySet.load(queries, planner.scene))
    assert metrics["eval/success_rate"] >= 0.5  # the 8 near goals, by the final approach
    for key in ("eval/success_rate", "eval/path_cost", "eval/success_rate_deterministic"):
        np.testing.assert_equal(again[key], metrics[key])
    last = [r for r in rows if r["metric"] == "eval/success_rate"][-1]
    assert float(last["value"]) == metrics["eval/success_rate"]
    state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    assert state["counters"]["frames"] == 512
    assert state["counters"]["updates"] == int(512 * 0.25)
    assert state["config"]["algo"]["name"] == "sac"
    assert (run_dir / "checkpoints" / "replay.pt").is_file()


def test_best_checkpoint_holds_the_best_held_out_evaluation(sac_run):
    """checkpoints/best.pt is the run at its evaluation of the highest held-out success (the
    lowest cost among equals, the first among those), as metrics.csv lists them; a run
    directory plans with it, and planning the queries again gives that evaluation's figures."""
    from mammrl.agents.checkpoint import checkpoint_path
    from mammrl.envs import QuerySet
    from mammrl.training.loop import evaluate

    run_dir, _, queries, _ = sac_run
    rows = read_metrics(run_dir)
    evals = {}
    for r in rows:
        if r["metric"] in ("eval/success_rate", "eval/path_cost"):
            evals.setdefault(int(r["frames"]), {})[r["metric"]] = float(r["value"])
    assert len(evals) >= 3
    best = min(evals, key=lambda f: (-evals[f]["eval/success_rate"], evals[f]["eval/path_cost"], f))
    state = load_checkpoint(run_dir / "checkpoints" / "best.pt")
    assert state["counters"]["frames"] == state["counters"]["best_frames"] == best
    assert state["counters"]["best_success"] == evals[best]["eval/success_rate"]
    assert checkpoint_path(run_dir) == run_dir / "checkpoints" / "best.pt"
    done = json.loads((run_dir / "done.json").read_text())
    assert done["best"]["frames"] == best and done["best"]["success_rate"] == evals[best]["eval/success_rate"]
    planner = PolicyPlanner.from_run(run_dir, fallback=None, shortcut=False)  # the in-run evaluation's
    again = evaluate(planner, QuerySet.load(queries, planner.scene))
    assert again["eval/success_rate"] == evals[best]["eval/success_rate"]
    np.testing.assert_allclose(again["eval/path_cost"], evals[best]["eval/path_cost"], rtol=1e-6)


def test_a_run_without_a_best_checkpoint_plans_with_its_last(run_copy):
    from mammrl.agents.checkpoint import checkpoint_path

    (run_copy / "checkpoints" / "best.pt").unlink()
    assert checkpoint_path(run_copy) == run_copy / "checkpoints" / "last.pt"


@pytest.mark.parametrize("algo", ["sac_no_entropy", "td3"])
def test_other_algorithms_share_the_loop(tmp_path, algo):
    from mammrl.envs import QuerySet
    from mammrl.training.loop import evaluate

    queries = _mixed_queries(tmp_path / "mixed.npz")
    metrics = train(config(f"algo={algo}", "train.max_frames=256", f"eval.query_file={queries}"), tmp_path)
    planner = PolicyPlanner.from_run(
        tmp_path / "checkpoints" / "last.pt", fallback=None
    )  # training's metric: the policy alone
    assert metrics["eval/success_rate"] >= 0.5  # the 8 near goals, by the final approach
    assert (
        evaluate(planner, QuerySet.load(queries, planner.scene))["eval/success_rate"]
        == metrics["eval/success_rate"]
    )
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["config"]["algo"]["name"] == algo


def _untimed(rows: list[dict]) -> list[tuple]:
    """Metric rows without what depends on the clock (time_s, time/*, eval/time_s)."""
    return [
        (r["frames"], r["episodes"], r["updates"], r["metric"], r["value"])
        for r in rows
        if not (r["metric"].startswith("time/") or r["metric"] == "eval/time_s")
    ]


def test_a_run_split_by_a_resume_follows_the_straight_run(tmp_path, monkeypatch):
    """The same run to 512 frames straight, and stopped at 192 and resumed to 512. What the
    loop promises: up to the stop the two are the same run (every logged value and, bitwise,
    the weights, optimisers, counters and random states at 192 frames); after it the resumed
    run keeps the straight run's schedule (the same log, eval and checkpoint rows, the same
    update count, the same counters' next points). It does not promise the same numbers
    after the stop: the episodes in progress there are not saved, and the resumed run starts
    fresh ones (test_resume_restores_weights_optimisers_replay_counters_and_random_states).
    The stop is a point of the run's schedule (it logs, evaluates and checkpoints at 192), so
    a lost counter shows as a row the straight run does not have."""
    import copy

    import mammrl.training.loop as loop

    saved, save = {}, loop.save_checkpoint

    def record(path, config, algorithm, counters, rng):
        saved[counters["frames"]] = copy.deepcopy({"algorithm": algorithm, "counters": counters, "rng": rng})
        return save(path, config, algorithm, counters, rng)

    monkeypatch.setattr(loop, "save_checkpoint", record)
    straight, split = tmp_path / "straight", tmp_path / "split"
    every = ["eval.every_frames=128", "checkpoint.every_frames=64"]
    train(config(*every, "train.max_frames=512"), straight)
    assert sorted(saved) == list(range(64, 513, 64))
    train(config(*every, "train.max_frames=192"), split)
    first = load_checkpoint(split / "checkpoints" / "last.pt")
    halfway = saved[192]
    for k, v in halfway["algorithm"]["loss_module"].items():
        assert torch.equal(first["algorithm"]["loss_module"][k], v), k
    for name, opt in halfway["algorithm"]["optimizers"].items():
        for key, value in opt["state"].items():
            for field, t in value.items():
                assert torch.equal(first["algorithm"]["optimizers"][name]["state"][key][field], t), name
    assert first["counters"] | {"elapsed_s": 0} == halfway["counters"] | {"elapsed_s": 0}
    for key in ("torch", "env", "her"):
        assert torch.equal(first["rng"][key], halfway["rng"][key]), key
    assert _untimed(read_metrics(split)) == [r for r in _untimed(read_metrics(straight)) if int(r[0]) <= 192]

    train(
        config(f"resume={split}"), tmp_path / "ignored", overrides=[f"resume={split}", "train.max_frames=512"]
    )
    assert not (tmp_path / "ignored").exists()
    end, straight_end = load_checkpoint(split / "checkpoints" / "last.pt"), saved[512]
    keep = ("frames", "updates", "next_log", "next_eval", "next_checkpoint")
    assert {k: end["counters"][k] for k in keep} == {k: straight_end["counters"][k] for k in keep}
    assert end["counters"]["frames"] == 512 and end["algorithm"]["num_updates"] == 128
    assert end["counters"]["episodes"] > first["counters"]["episodes"]
    rows, straight_rows = read_metrics(split), read_metrics(straight)
    frames = [int(r["frames"]) for r in rows]
    assert frames == sorted(frames) and min(frames) < 192  # one CSV, appended to

    # a log window's episodes: the resumed run's fresh episodes end at other log points
    window = {"success_ratio", "episode_reward", "episode_length", "path_length", "episodes_in_window"}

    def schedule(rows, episodes: bool):
        return [
            (r["frames"], r["updates"], r["metric"])
            for r in rows
            if (r["metric"].removeprefix("train/") in window) == episodes
        ]

    assert schedule(rows, False) == schedule(straight_rows, False)
    assert any(int(frames) > 192 for frames, _, _ in schedule(rows, True))
    assert json.loads((split / "done.json").read_text())["reason"] == "max_frames=512"


def test_resume_restores_weights_optimisers_replay_counters_and_random_states(tmp_path, monkeypatch):
    """What a resumed run starts from is, bitwise, what the first run saved: every weight and
    optimiser state, the replay's contents, the counters and all five random generators.
    (Episodes in progress at the stop and the envs' states are not saved: a resumed run
    starts fresh episodes, so it does not continue a straight run step for step.)"""
    import random

    import mammrl.training.loop as loop

    replays = []
    make_replay = loop.make_replay
    monkeypatch.setattr(loop, "make_replay", lambda *a: replays.append(make_replay(*a)) or replays[-1])
    train(config("train.max_frames=256"), tmp_path)
    saved = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    stored = replays[0].buffer[: len(replays[0])]
    seen = {}

    def check(cfg, env, algo, c, device):
        seen["ok"] = True
        state = algo.state_dict()
        for k, v in saved["algorithm"]["loss_module"].items():
            assert torch.equal(state["loss_module"][k], v), k
        for name, opt in saved["algorithm"]["optimizers"].items():
            for key, value in opt["state"].items():
                for field, t in value.items():
                    assert torch.equal(state["optimizers"][name]["state"][key][field], t), (name, field)
        assert loop.asdict(c) == saved["counters"]
        replay = replays[-1]
        assert len(replay) == len(stored) > 0
        assert (replay.buffer[: len(replay)] == stored).all()
        assert torch.equal(torch.get_rng_state(), saved["rng"]["torch"])
        legacy = np.random.get_state()  # noqa: NPY002 - the state the loop saves and restores
        assert all(np.array_equal(a, b) for a, b in zip(legacy, saved["rng"]["numpy"], strict=True))
        assert random.getstate() == saved["rng"]["python"]
        assert torch.equal(env._generator.get_state(), saved["rng"]["env"])
        assert torch.equal(replay.generator.get_state(), saved["rng"]["her"])
        return make_collector(cfg, env, algo, c, device)

    make_collector = loop.make_collector
    monkeypatch.setattr(loop, "make_collector", check)
    train(config(f"resume={tmp_path}"), tmp_path, overrides=[f"resume={tmp_path}", "train.max_frames=320"])
    assert seen["ok"]


def test_crash_mid_checkpoint_keeps_the_previous_one(tmp_path, monkeypatch):
    path = tmp_path / "last.pt"
    save_atomic({"format": "x", "n": 1}, path)

    def broken_save(obj, f):
        f.write(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        save_atomic({"n": 2}, path)
    monkeypatch.undo()
    assert torch.load(path, weights_only=False) == {"format": "x", "n": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["last.pt"]


def test_corrupted_checkpoint_is_a_clear_error(sac_run, tmp_path):
    run_dir = sac_run[0]
    good = (run_dir / "checkpoints" / "last.pt").read_bytes()
    bad = tmp_path / "bad.pt"
    bad.write_bytes(good[: len(good) // 2])
    with pytest.raises(CheckpointError, match=r"bad.pt is corrupted or not a checkpoint"):
        PolicyPlanner.from_run(bad)
    torch.save({"weights": 1}, bad)
    with pytest.raises(CheckpointError, match=r"is not a mammrl checkpoint"):
        PolicyPlanner.from_run(bad)
    with pytest.raises(CheckpointError, match=r"has no checkpoint"):
        PolicyPlanner.from_run(tmp_path)


def test_mismatched_checkpoint_is_a_clear_error(sac_run, tmp_path):
    run_dir = sac_run[0]
    state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    state["config"]["network"]["actor"] = [64, 64]  # the weights are [32, 32]
    save_atomic(state, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match=r"does not match the sac networks"):
        PolicyPlanner.from_run(tmp_path / "mismatch.pt")


def test_planner_from_run_plans(sac_run):
    """The restored actor acts as the trained one did, and plans the same paths."""
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from mammrl.envs import make_query_set

    run_dir, _, _, trained = sac_run
    planner = PolicyPlanner.from_run(run_dir / "checkpoints" / "last.pt")
    qs = make_query_set(planner.scene, 8, seed=9, min_distance=planner.env_config.goal_tolerance)
    td = TensorDict({"observation": qs.start, "desired_goal": qs.goal}, [8])
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        assert torch.equal(trained.actor(td.clone())["action"], planner.actor(td.clone())["action"])
    result = planner.plan(qs.start, qs.goal)
    same = PolicyPlanner(trained.actor, planner.scene, planner.env_config, **planner.options).plan(
        qs.start, qs.goal
    )
    assert result.success.tolist() == same.success.tolist()
    for a, b in zip(result.paths, same.paths, strict=True):
        assert (a is None and b is None) or np.array_equal(a, b)


@pytest.mark.parametrize("group,bad", [("algo", "ppo"), ("preset", "turbo"), ("scene", "octo_arm")])
def test_unknown_config_names_list_the_options(group, bad):
    with pytest.raises(MissingConfigException, match=rf"Could not find '{group}/{bad}'") as err:
        config(f"{group}={bad}")
    assert "Available options" in str(err.value)


def test_command_line_error_lists_the_algorithms():
    proc = subprocess.run(
        [sys.executable, "-m", "mammrl.train", "algo=ppo"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2 and proc.stderr.startswith("error: ") and len(proc.stderr.splitlines()) == 1
    assert "Could not find 'algo/ppo'" in proc.stderr
    for name in ("sac", "sac_no_entropy", "td3"):
        assert name in proc.stderr


def test_paper_preset_is_table_2():
    cfg = config("preset=paper", tiny=False)
    assert list(cfg.network.actor) == [800, 500, 400, 400, 300] == list(cfg.network.critic)
    assert list(cfg.network.features) == ["q", "goal"]
    assert cfg.algo.lr == 1e-4 and cfg.replay.batch_size == 512 and cfg.replay.capacity == 1_000_000
    assert (
        cfg.env.max_steps == 100 and cfg.algo.tau == 0.005 and cfg.algo.gamma == 0.98 and cfg.algo.beta == 0.2
    )
    assert cfg.env.noise_std == 0.002 and cfg.env.alpha == 0.3813 and cfg.env.eta == 0.2
    assert cfg.train.max_episodes == 300_000 and cfg.her.strategy == "future" and cfg.her.k == 4


def test_wandb_offline_run_holds_the_metrics(tmp_path):
    train(config("logger=wandb", "train.max_frames=256"), tmp_path)
    runs = list((tmp_path / "wandb").glob("offline-run-*/run-*.wandb"))
    assert len(runs) == 1
    data = runs[0].read_bytes()
    for name in (b"eval/success_rate", b"train/episode_reward", b"loss/qvalue", b"time/fps"):
        assert name in data


def test_train_compile_compiles_the_algorithm(tmp_path, monkeypatch):
    """train.compile=true (the default) calls the algorithm's compile() before the first update;
    that compiled updates match eager ones is tests/agents/test_algorithms.py's to show."""
    from mammrl.agents.sac import SAC

    calls = []
    original = SAC.update
    monkeypatch.setattr(SAC, "compile", lambda self: calls.append(self.num_updates))
    monkeypatch.setattr(
        SAC, "update", lambda self, b, **kw: calls.append("update") or original(self, b, **kw)
    )
    train(config("train.compile=true", "train.max_frames=256"), tmp_path)
    updates = load_checkpoint(tmp_path / "checkpoints" / "last.pt")["algorithm"]["num_updates"]
    assert updates > 0 and calls == [0] + ["update"] * updates
    assert config(tiny=False).train.compile is True


# --------------------------------------------------------------------------- resume and config checks


def _train_cli(cwd, *args, timeout=300):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(Path(__file__).parents[2])}
    return subprocess.run(
        [sys.executable, "-m", "mammrl.train", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=env,
    )


def test_readme_resume_command_extends_a_run_that_stopped_on_its_wall_time(tmp_path):
    """The README's `python -m mammrl.train resume=RUN train.max_frames=N` on a run whose
    wall-time limit ended it: it continues to N frames, in RUN, and makes no other directory."""
    run = tmp_path / "run"
    train(config("train.max_frames=null", "train.max_wall_time_s=0.5"), run)
    first = load_checkpoint(run / "checkpoints" / "last.pt")["counters"]
    assert first["elapsed_s"] >= 0.5
    target = first["frames"] + 256
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    assert "python -m mammrl.train resume=outputs/dual_arm/sac/<run> train.max_frames=4000000" in readme
    proc = _train_cli(tmp_path, f"resume={run}", f"train.max_frames={target}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    second = load_checkpoint(run / "checkpoints" / "last.pt")["counters"]
    assert second["frames"] == target
    assert json.loads((run / "done.json").read_text())["reason"] == f"max_frames={target}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no stray outputs/ directory


class _Clock:
    """The loop's ``time`` module with a clock the test moves: ``perf_counter`` reads ``now``."""

    def __init__(self):
        import time

        self.now, self._time = 0.0, time

    def perf_counter(self) -> float:
        return self.now

    def __getattr__(self, name):
        return getattr(self._time, name)


def _ticking(monkeypatch, seconds_per_batch: float) -> None:
    """The training loop's clock advances ``seconds_per_batch`` with every collected batch and
    never otherwise, so a wall-time limit binds at the same batch on any machine."""
    import mammrl.training.loop as loop

    clock, make = _Clock(), loop.make_collector

    class Ticking:
        def __init__(self, collector):
            self._collector = collector

        def __iter__(self):
            for batch in self._collector:
                clock.now += seconds_per_batch
                yield batch

        def __getattr__(self, name):
            return getattr(self._collector, name)

    monkeypatch.setattr(loop, "time", clock)
    monkeypatch.setattr(loop, "make_collector", lambda *a: Ticking(make(*a)))


@pytest.mark.parametrize(
    "limit,column",
    [("train.max_wall_time_s=0.5", "time/elapsed_s"), ("train.max_episodes=20", "episodes")],
)
def test_a_run_stops_at_the_first_batch_past_its_limit(tmp_path, monkeypatch, limit, column):
    """With a log row per batch: the last row is past the limit, the one before is not. The
    wall time is the loop's clock moved 0.125 s per batch: the limit is reached, exactly, by
    the fourth batch."""
    _ticking(monkeypatch, 0.125)
    train(config("train.max_frames=null", limit, "train.log_every_frames=64"), tmp_path)
    name, value = limit.removeprefix("train.").split("=")
    assert json.loads((tmp_path / "done.json").read_text())["reason"] == f"{name}={value}"
    rows = [r for r in read_metrics(tmp_path) if r["metric"] == "time/elapsed_s"]
    seen = [float(r["value"]) if column == "time/elapsed_s" else int(r[column]) for r in rows]
    assert len(seen) >= 2 and seen[-1] >= float(value) > seen[-2]
    counters = load_checkpoint(tmp_path / "checkpoints" / "last.pt")["counters"]
    key = {"time/elapsed_s": "elapsed_s", "episodes": "episodes"}[column]
    assert counters[key] >= float(value) and counters["frames"] == int(rows[-1]["frames"])
    if column == "time/elapsed_s":  # the clock's own readings, batch by batch
        assert seen == [0.125, 0.25, 0.375, 0.5] and counters["frames"] == 4 * 64


def test_a_runs_setup_counts_in_its_wall_time(tmp_path, monkeypatch):
    """Building the run (here its collector, 0.3 s on the loop's clock) is part of its wall-time
    budget, so that a budget is the command's time: a 0.5 s limit binds at the second batch of
    0.125 s, not the fourth."""
    import mammrl.training.loop as loop

    _ticking(monkeypatch, 0.125)
    clock, make = loop.time, loop.make_collector

    def slow(*args):
        clock.now += 0.3
        return make(*args)

    monkeypatch.setattr(loop, "make_collector", slow)
    train(config("train.max_frames=null", "train.max_wall_time_s=0.5", "train.log_every_frames=64"), tmp_path)
    seen = [float(r["value"]) for r in read_metrics(tmp_path) if r["metric"] == "time/elapsed_s"]
    assert seen == pytest.approx([0.425, 0.55])
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["counters"]["frames"] == 2 * 64


def test_reached_limits_names_each_limit_reached():
    from mammrl.training.loop import Counters, reached_limits

    cfg = config("train.max_frames=100", "train.max_episodes=5", "train.max_wall_time_s=2.0").train
    assert reached_limits(cfg, Counters(frames=99, episodes=4, elapsed_s=1.9)) == []
    assert reached_limits(cfg, Counters(frames=100, episodes=4, elapsed_s=2.0)) == [
        "max_frames",
        "max_wall_time_s",
    ]
    assert reached_limits(cfg, Counters(frames=0, episodes=5)) == ["max_episodes"]
    default = config(tiny=False).train  # make run: the 30-minute wall time is its only limit
    assert (default.max_frames, default.max_episodes, default.max_wall_time_s) == (None, None, 1800)


def test_finished_run_resumed_without_a_new_limit_is_an_error(run_copy):
    run = run_copy
    with pytest.raises(ConfigError, match=r"is finished \(max_frames reached at 128 frames.*set a new limit"):
        train(config(f"resume={run}"), run, overrides=[f"resume={run}"])
    with pytest.raises(ConfigError, match=r"already reached max_frames=64"):
        train(config(f"resume={run}"), run, overrides=[f"resume={run}", "train.max_frames=64"])


def test_failed_resume_keeps_the_run_config(run_copy):
    run = run_copy
    before = (run / "config.yaml").read_bytes()
    overrides = [f"resume={run}", "network.actor=[64]", "train.max_frames=256"]
    with pytest.raises(CheckpointError, match="does not match the sac networks"):
        train(config(f"resume={run}"), run, overrides=overrides)
    assert (run / "config.yaml").read_bytes() == before


def test_failed_resume_from_the_command_line_is_one_line_and_leaves_nothing(tmp_path, run_copy):
    run = run_copy
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    proc = _train_cli(tmp_path, f"resume={run}", "network.actor=[64]", "train.max_frames=256")
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: checkpoint") and "Traceback" not in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    after = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    assert {p: after[p] for p in before} == before  # nothing saved is changed or lost ...
    assert {p.name for p in set(after) - set(before)} <= {"train.log"}  # ... only Hydra's log is added


@pytest.mark.parametrize(
    "override,message",
    [
        ("train.max_frames=-5", r"train.max_frames=-5 is invalid; expected null or an integer >= 1"),
        ("+train.max_framez=100", r"unknown config key train.'max_framez'; did you mean 'max_frames'\?"),
        ("+trian.max_frames=100", r"unknown config key 'trian'; did you mean 'train'\?"),
        ("algo.beta=-1", r"invalid SAC config"),
        ("+algo.betta=0.1", r"unknown config key algo.'betta'; did you mean 'beta'\?"),
        ("eval.attempts=0", r"eval.attempts=0 is invalid; expected an integer >= 1"),
        ("collector.frames_per_batch=60", r"frames_per_batch=60 must be a multiple of collector.num_envs=8"),
        ("train.max_frames=null", r"set at least one of train.max_frames"),
        ("device=tpu", r"device='tpu' is not"),
    ],
)
def test_bad_config_values_fail_before_anything_is_created(tmp_path, override, message):
    run = tmp_path / "run"
    with pytest.raises(ValueError, match=message):
        train(config(override), run)
    assert not run.exists()


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")
def test_cuda_on_a_machine_without_it_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match=r"device=.cuda., but CUDA is not available on this machine"):
        train(config("device=cuda"), tmp_path / "run")
    assert not (tmp_path / "run").exists()
    proc = _train_cli(tmp_path, "device=cuda", "hydra.run.dir=run")
    assert proc.returncode == 2 and proc.stderr.startswith("error: device='cuda'")
    assert "Traceback" not in proc.stderr and not (tmp_path / "run").exists()


def test_done_json_is_strict_json(tmp_path):
    train(config("train.max_frames=64", "eval.num_queries=2"), tmp_path)

    def reject(constant):
        raise ValueError(f"non-standard JSON constant {constant}")

    done = json.loads((tmp_path / "done.json").read_text(), parse_constant=reject)
    assert done["counters"]["frames"] == 64
    assert all(v is None or np.isfinite(v) for v in done["eval"].values())


def test_progress_follows_the_nearest_limit():
    from mammrl.training.loop import Counters, Progress

    cfg = config("train.max_frames=1000", "train.max_wall_time_s=100").train
    progress = Progress(cfg, Counters(frames=100, elapsed_s=50.0))
    try:
        assert progress.fraction(Counters(frames=100, elapsed_s=50.0)) == (0.5, "max_wall_time_s=100")
        assert progress.fraction(Counters(frames=900, elapsed_s=50.0)) == (0.9, "max_frames=1000")
        progress.update(Counters(frames=900, elapsed_s=50.0), held_out=0.75)
        assert progress.postfix == {"held_out": "0.75"}
    finally:
        progress.close()


@pytest.mark.parametrize(
    "override,message",
    [
        ("algo=td3", r"'algo=td3' would replace the whole 'algo' section"),
        ("logger=none", r"'logger=none' would replace the whole 'logger' section"),
        ("~train.max_episodes", r"would delete 'train.max_episodes'"),
        ("preset=paper", r"'preset=paper' would replace the whole 'preset' section"),
    ],
)
def test_resume_refuses_to_replace_a_section(run_copy, override, message):
    run = run_copy
    overrides = [f"resume={run}", override, "train.max_frames=256"]
    with pytest.raises(ConfigError, match=message):
        train(config(f"resume={run}"), run, overrides=overrides)


def test_resume_of_a_missing_run_leaves_no_directory(tmp_path):
    proc = _train_cli(tmp_path, f"resume={tmp_path / 'typo'}")
    assert (
        proc.returncode == 2
        and proc.stderr.startswith("error: checkpoint")
        and "does not exist" in proc.stderr
    )
    assert not (tmp_path / "typo").exists()


def test_resume_fills_a_section_the_run_predates(run_copy):
    """A run saved before a config section existed (here: demos) resumes with today's default."""
    run = run_copy
    state = load_checkpoint(run / "checkpoints" / "last.pt")
    del state["config"]["demos"]
    save_atomic(state, run / "checkpoints" / "last.pt")
    train(config(f"resume={run}"), run, overrides=[f"resume={run}", "train.max_frames=192"])
    assert load_checkpoint(run / "checkpoints" / "last.pt")["counters"]["frames"] == 192


def test_resume_fills_a_key_the_run_predates(run_copy):
    """A run saved before eval.queries_per_layout existed resumes with today's default of the
    key, the rest of its section its own."""
    run = run_copy
    state = load_checkpoint(run / "checkpoints" / "last.pt")
    del state["config"]["eval"]["queries_per_layout"]
    state["config"]["eval"]["num_queries"] = 12
    save_atomic(state, run / "checkpoints" / "last.pt")
    train(config(f"resume={run}"), run, overrides=[f"resume={run}", "train.max_frames=192"])
    saved = load_checkpoint(run / "checkpoints" / "last.pt")["config"]["eval"]
    assert saved["queries_per_layout"] == 10 and saved["num_queries"] == 12


def test_init_from_starts_a_three_arm_run_from_two_arm_weights(tmp_path):
    """init_from: a triple_arm run starts from a dual_arm run's arm-network weights (no
    update yet at 64 frames); its optimisers and counters are its own. resume with it is
    an error. Without triple_arm's PRM demonstrations (2,000 PRM plans, most of the time):
    they fill the replay, which no assertion here reads."""
    arms = ["network.arch=arms", "network.arm_embed=16", "network.attention_heads=2"]
    two, three = tmp_path / "two", tmp_path / "three"
    train(config(*arms, "train.max_frames=128"), two)
    start = [f"init_from={two}", "train.max_frames=64", "train.utd_ratio=0.001", "demos.episodes=0"]
    train(config(*arms, "scene=triple_arm", *start), three)
    source, started = (load_checkpoint(r / "checkpoints" / "last.pt") for r in (two, three))
    theirs, own = (s["algorithm"]["loss_module"] for s in (source, started))
    scene_buffers = ("base", "centre", "radius")
    weights = [k for k in own if "_network_params." in k and k.rsplit(".", 1)[-1] not in scene_buffers]
    assert weights and all(torch.equal(own[k], theirs[k]) for k in weights)
    assert started["algorithm"]["num_updates"] == 0 and started["counters"]["frames"] == 64
    assert started["algorithm"]["optimizers"]["actor"]["state"] == {}
    with pytest.raises(ConfigError, match="resume .* or init_from .*not both"):
        train(config(f"resume={two}", f"init_from={two}"), tmp_path / "x")


def test_init_from_takes_the_weights_but_not_the_temperature(finished_run, tmp_path):
    """init_from carries the networks' weights, not the entropy temperature: the source runs
    with beta = 0.2 fixed, the new run starts its learned temperature at its own beta = 0.3
    (no update yet at 64 frames), towards its own target entropy."""
    import math

    run = tmp_path / "run"
    own = ["algo.beta=0.3", "algo.target_entropy=-1.0", "train.max_frames=64", "train.utd_ratio=0.001"]
    train(config(f"init_from={finished_run}", *own), run)
    source, started = (load_checkpoint(r / "checkpoints" / "last.pt") for r in (finished_run, run))
    theirs, ours = (s["algorithm"]["loss_module"] for s in (source, started))
    assert float(theirs["log_alpha"]) == pytest.approx(math.log(0.2))
    assert float(ours["log_alpha"]) == pytest.approx(math.log(0.3))
    assert started["algorithm"]["num_updates"] == 0 and "alpha" in started["algorithm"]["optimizers"]
    assert float(ours["_target_entropy"]) == -6.0
    weights = [k for k in ours if "_network_params." in k]
    assert weights and all(torch.equal(ours[k], theirs[k]) for k in weights)


def test_init_from_a_missing_run_is_a_clear_error(tmp_path):
    """A path that does not exist, or a directory without a checkpoint: one error naming it,
    before anything of the new run is written; from the command line, one line and status 2."""
    run, empty = tmp_path / "run", tmp_path / "empty"
    with pytest.raises(CheckpointError, match=rf"^no run directory or checkpoint file '{tmp_path}/typo'$"):
        train(config(f"init_from={tmp_path / 'typo'}"), run)
    empty.mkdir()
    with pytest.raises(CheckpointError, match=rf"^run directory '{empty}' has no checkpoint \(expected "):
        train(config(f"init_from={empty}"), run)
    assert not run.exists()
    proc = _train_cli(tmp_path, f"init_from={tmp_path / 'typo'}", "hydra.run.dir=run")
    assert (
        proc.returncode == 2
        and proc.stderr == f"error: no run directory or checkpoint file '{tmp_path}/typo'\n"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]


def test_a_run_saved_without_joint_limits_plans_with_the_shipped_ones(finished_run, tmp_path):
    """A checkpoint whose scene config predates joint limits gets the shipped scene's (the
    geometry is the same); one that gives its own keeps them."""
    import copy

    from mammrl.agents.checkpoint import restore_actor

    state = load_checkpoint(finished_run / "checkpoints" / "last.pt")

    def strip(node, set_to=None):
        if isinstance(node, dict):
            for key in ("velocity", "acceleration"):
                if key in node and set_to is None:
                    del node[key]
                elif key in node:
                    node[key] = set_to
            for v in node.values():
                strip(v, set_to)
        elif isinstance(node, list):
            for v in node:
                strip(v, set_to)

    old, own = (dict(copy.deepcopy(state), version=1) for _ in range(2))  # as such runs were saved
    strip(old["config"]["scene"])
    strip(own["config"]["scene"], set_to=2.0)
    for name, s, expected in (("old", old, 4.817), ("own", own, 2.0)):
        save_atomic(s, tmp_path / f"{name}.pt")
        scene = restore_actor(tmp_path / f"{name}.pt")[1]
        assert torch.allclose(scene.velocity_limits, torch.full((6,), expected))


def test_a_family_trains_one_arm_network_that_plans_a_cell_it_never_saw(tmp_path):
    """scene=workcells: episodes in drawn cells of 2 to 6 arms, the arm network on their rows;
    the run plans queries of held-out cells (its in-run queries are of cells it never
    trained in), and every path it returns is valid in its cell's own scene."""
    from mammrl.agents.checkpoint import checkpoint_path, load_checkpoint

    run = tmp_path / "run"
    arms = ["network.arm_embed=16", "network.attention_heads=2", "eval.num_queries=20"]
    metrics = train(
        config("scene=workcells", "curriculum=[]", "demos.episodes=3", *arms, "eval.queries_per_layout=5"),
        run,
    )
    assert 0.0 <= metrics["eval/success_rate"] <= 1.0
    state = load_checkpoint(checkpoint_path(run))
    assert state["config"]["network"]["arch"] == "arms" and "cell" in state["config"]["scene"]
    planner = PolicyPlanner.from_run(run, fallback=None)
    cells = planner.scene.sample_layouts(2, seed=123)
    from mammrl.problem.sampling import sample_queries

    obstacles = torch.as_tensor(cells, dtype=planner.scene.dtype).repeat_interleave(3, 0)
    start, goal = sample_queries(planner.scene, 6, torch.Generator().manual_seed(0), 0.1, obstacles)
    result = planner.plan(start, goal, obstacles)
    mask = planner.scene.joint_mask(obstacles)
    for i, path in enumerate(result.paths):
        if path is None:
            continue
        own = planner.scene.cell_scene(cells[i // 3])
        pts = torch.as_tensor(path)[:, mask[i]]
        assert own.segment_valid(pts[:-1], pts[1:], 0.01).all()
        assert np.allclose(path[:, ~mask[i].numpy()], path[0, ~mask[i].numpy()])  # the empty slots stay


def test_the_mlp_is_refused_on_a_family_before_anything_is_created(tmp_path):
    with pytest.raises(ValueError, match=r"network.arch=arms with network.obstacle_tokens=true"):
        train(
            config("scene=workcells", "network.arch=mlp", "network.obstacle_tokens=false"), tmp_path / "run"
        )
    assert not (tmp_path / "run").exists()
