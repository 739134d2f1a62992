"""A tiny multirun end to end with submitit's local executor: one failing job does not lose
the other's results, and a rerun skips the finished job."""

import subprocess
import sys

from tests.training.test_train import TINY

FLAGS = [o for o in TINY if not o.startswith("train.max_frames")] + [
    "train.max_frames=128",
    "eval.attempts=1",
]


def _sweep(sweep_dir):
    cmd = [
        sys.executable,
        "-m",
        "mammrl.train",
        "--config-dir",
        "sweeps",
        "--multirun",
        "+sweep=ablation",
        "+launcher=local",
        f"hydra.sweep.dir={sweep_dir}",
        "hydra.sweep.subdir=alpha${env.alpha}",
        "hydra.launcher.cpus_per_task=1",
        "algo=sac",
        "seed=0",
        "env.alpha=0.3813,-1.0",
        *FLAGS,
    ]
    return subprocess.run(
        cmd, capture_output=True, text=True, timeout=600, env={"OMP_NUM_THREADS": "1", **_env()}
    )


def _env():
    import os

    return {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}


def test_failing_job_keeps_the_others_and_rerun_skips_finished(tmp_path):
    first = _sweep(tmp_path)
    assert first.returncode != 0  # the alpha=-1 job failed ...
    job_output = "".join(p.read_text() for p in tmp_path.rglob("*") if p.suffix in (".err", ".out", ".log"))
    assert "alpha=-1.0 is invalid" in first.stderr + first.stdout + job_output
    good = tmp_path / "alpha0.3813"
    assert (good / "done.json").is_file() and (
        good / "checkpoints" / "last.pt"
    ).is_file()  # ... the other finished
    assert not (tmp_path / "alpha-1.0" / "done.json").exists()
    mtime = (good / "done.json").stat().st_mtime_ns
    second = _sweep(tmp_path)
    assert second.returncode != 0
    assert (good / "done.json").stat().st_mtime_ns == mtime  # skipped, not retrained
    logs = "".join(p.read_text() for p in tmp_path.rglob("*.log")) + second.stdout + second.stderr
    assert "is finished (done.json); skipping" in logs


def test_evaluate_a_sweep_names_jobs_for_the_report(tmp_path):
    from hydra import compose, initialize_config_dir

    from mammrl.evaluate import run_evaluation, sweep_runs
    from mammrl.paths import conf_dir
    from mammrl.training.loop import train
    from tests.training.test_train import config

    for seed in (0, 1):
        train(config(f"seed={seed}", "train.max_frames=128"), tmp_path / "sac" / f"seed{seed}")
    assert sorted(sweep_runs(tmp_path)) == ["sac-seed0", "sac-seed1"]
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                f"sweep={tmp_path}",
                "queries.num=2",
                "prm.n_samples=200",
                "reference.enabled=false",
                "logger.backend=none",
                "attempts=1",
                f"cache_dir={tmp_path / 'cache'}",
            ],
        )
    ev, files = run_evaluation(cfg, tmp_path / "evaluate")
    assert set(ev.records) == {"sac-seed0", "sac-seed1", "prm"}
    from mammrl.report import aggregate

    groups = aggregate(tmp_path)
    assert list(groups) == ["sac"] and len(groups["sac"]["jobs"]) == 2
