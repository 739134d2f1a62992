"""The training loop end to end with tiny settings: run directory, resume, checkpoints, configs."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.errors import MissingConfigException

from mammrl.paths import conf_dir
from mammrl.planners import PolicyPlanner
from mammrl.training.checkpoint import CheckpointError, load_checkpoint, save_atomic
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
def sac_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("sac")
    metrics = train(config("algo=sac"), run_dir)
    return run_dir, metrics


def test_run_directory_holds_config_metrics_and_checkpoints(sac_run):
    run_dir, metrics = sac_run
    assert (run_dir / "config.yaml").is_file()
    rows = read_metrics(run_dir)
    names = {r["metric"] for r in rows}
    expected = ["train/success_ratio", "train/episode_reward", "eval/success_rate", "eval/time_s"]
    expected += ["loss/actor", "loss/qvalue", "loss/value", "time/fps"]
    assert set(expected) <= names
    assert 0.0 <= metrics["eval/success_rate"] <= 1.0
    state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    assert state["counters"]["frames"] == 512
    assert state["counters"]["updates"] == int(512 * 0.25)
    assert state["config"]["algo"]["name"] == "sac"
    assert (run_dir / "checkpoints" / "replay.pt").is_file()


@pytest.mark.parametrize("algo", ["sac_no_entropy", "td3"])
def test_other_algorithms_share_the_loop(tmp_path, algo):
    metrics = train(config(f"algo={algo}", "train.max_frames=256"), tmp_path)
    assert 0.0 <= metrics["eval/success_rate"] <= 1.0
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["config"]["algo"]["name"] == algo


def test_resume_continues_with_the_same_counters(tmp_path):
    train(config("train.max_frames=256"), tmp_path)
    first = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert first["counters"]["frames"] == 256
    train(
        config(f"resume={tmp_path}"),
        tmp_path / "ignored",
        overrides=[f"resume={tmp_path}", "train.max_frames=512"],
    )
    second = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert second["counters"]["frames"] == 512
    assert second["counters"]["updates"] == 128
    assert second["counters"]["episodes"] > first["counters"]["episodes"]
    assert second["algorithm"]["num_updates"] == 128
    frames = [int(r["frames"]) for r in read_metrics(tmp_path)]
    assert frames == sorted(frames) and max(frames) == 512 and min(frames) < 256  # one appended CSV
    assert not (tmp_path / "ignored").exists()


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
    run_dir, _ = sac_run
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
    run_dir, _ = sac_run
    state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    state["config"]["network"]["actor"] = [64, 64]  # the weights are [32, 32]
    save_atomic(state, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match=r"does not match the sac networks"):
        PolicyPlanner.from_run(tmp_path / "mismatch.pt")


def test_planner_from_run_plans(sac_run):
    run_dir, _ = sac_run
    planner = PolicyPlanner.from_run(run_dir)
    from mammrl.envs import make_query_set

    qs = make_query_set(planner.scene, 8, seed=9, min_distance=planner.env_config.goal_tolerance)
    result = planner.plan(qs.start, qs.goal)
    assert result.success.shape == (8,) and len(result.paths) == 8 and result.time_s > 0


@pytest.mark.parametrize("group,bad", [("algo", "ppo"), ("preset", "turbo"), ("scene", "quad_arm")])
def test_unknown_config_names_list_the_options(group, bad):
    with pytest.raises(MissingConfigException, match=rf"Could not find '{group}/{bad}'") as err:
        config(f"{group}={bad}")
    assert "Available options" in str(err.value)


def test_command_line_error_lists_the_algorithms():
    proc = subprocess.run(
        [sys.executable, "-m", "mammrl.train", "algo=ppo"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode != 0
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


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_compiled_updates_train(tmp_path, algo):
    """The fast preset compiles the update; the compiled path trains and checkpoints."""
    metrics = train(config(f"algo={algo}", "train.compile=true", "train.max_frames=256"), tmp_path)
    assert 0.0 <= metrics["eval/success_rate"] <= 1.0
    state = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert state["algorithm"]["num_updates"] == 64
