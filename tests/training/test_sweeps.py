"""A tiny multirun end to end with submitit's local executor: one failing job does not lose
the other's results, and a rerun skips the finished job."""

import json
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
    failed = json.loads((tmp_path / "alpha-1.0" / "failed.json").read_text())["error"]
    assert "alpha=-1.0 is invalid" in failed  # the report lists it with this error
    mtime = (good / "done.json").stat().st_mtime_ns
    second = _sweep(tmp_path)
    assert second.returncode != 0
    assert (good / "done.json").stat().st_mtime_ns == mtime  # skipped, not retrained
    logs = "".join(p.read_text() for p in tmp_path.rglob("*.log")) + second.stdout + second.stderr
    assert "is finished (done.json); skipping" in logs
