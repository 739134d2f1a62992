"""The Ray launcher (``+launcher=ray``, mammrl.training.ray_launcher) on a local Ray cluster the
test starts: a tiny multirun joins it, a failing job keeps the other's results, a rerun skips
the finished job, the report aggregates the sweep, and bad launcher values are refused."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import ray
import yaml
from omegaconf import OmegaConf
from ray._private.state import jobs as ray_jobs

from mammrl.report import report, write
from mammrl.training.ray_launcher import RayLauncher, RayLauncherError
from tests.training.test_sweeps import FLAGS

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def cluster():
    """A two-CPU Ray cluster on this machine, the test's own; its address."""
    ctx = ray.init(
        address="local",
        num_cpus=2,
        include_dashboard=False,
        object_store_memory=100_000_000,
        configure_logging=False,
    )
    try:
        yield ctx.address_info["gcs_address"]
    finally:
        ray.shutdown()


def _train(cwd: Path, *overrides: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "mammrl.train", "--config-dir", str(ROOT / "sweeps"), "--multirun"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([*cmd, *overrides], capture_output=True, text=True, timeout=600, env=env, cwd=cwd)


def _sweep(cwd: Path, address: str) -> subprocess.CompletedProcess:
    """Two jobs, one failing (alpha=-1), on the cluster at ``address``; the sweep directory is
    relative to the driver's working directory, which the jobs must share."""
    return _train(
        cwd,
        "+sweep=ablation",
        "+launcher=ray",
        f"hydra.launcher.address={address}",
        "hydra.launcher.object_store_memory=null",
        "hydra.sweep.dir=sweep",
        "hydra.sweep.subdir=alpha${env.alpha}",
        "algo=sac",
        "seed=0",
        "env.alpha=0.3813,-1.0",
        *FLAGS,
    )


def _sweep_drivers() -> list[dict]:
    """The Ray jobs (drivers) of the test's cluster that were ``+launcher=ray`` sweeps."""
    return [j for j in ray_jobs() if "+launcher=ray" in j["Entrypoint"]]


def test_sweep_on_a_ray_cluster_resumes_and_reports(cluster, tmp_path):
    first = _sweep(tmp_path, cluster)
    out = first.stdout + first.stderr
    assert first.returncode != 0, out[-3000:]  # the alpha=-1 job failed ...
    assert len(_sweep_drivers()) == 1  # the sweep joined the test's cluster, not one of its own
    assert "(_run_sweep_job pid=" in out  # its jobs ran as Ray tasks (their output forwarded)
    sweep = tmp_path / "sweep"
    good, bad = sweep / "alpha0.3813", sweep / "alpha-1.0"
    assert (good / "done.json").is_file() and (good / "checkpoints" / "last.pt").is_file(), out[-3000:]
    assert not (bad / "done.json").exists()
    assert "alpha=-1.0 is invalid" in json.loads((bad / "failed.json").read_text())["error"]
    ids = {
        yaml.safe_load((j / ".hydra" / "hydra.yaml").read_text())["hydra"]["job"]["id"] for j in (good, bad)
    }
    assert ids == {"ray_0", "ray_1"}

    mtime = (good / "done.json").stat().st_mtime_ns
    second = _sweep(tmp_path, cluster)
    assert second.returncode != 0
    assert len(_sweep_drivers()) == 2
    assert (good / "done.json").stat().st_mtime_ns == mtime  # skipped, not retrained
    assert "is finished (done.json); skipping" in (good / "train.log").read_text()

    done = json.loads((good / "done.json").read_text())
    groups = report(sweep)["groups"]
    assert sorted(groups) == ["env.alpha=-1.0", "env.alpha=0.3813"]
    finished = groups["env.alpha=0.3813"]["training"]
    assert finished["frames"] == [done["counters"]["frames"]]  # metrics.csv's last eval row ...
    assert finished["success"] == [done["eval"]["eval/success_rate"]]  # ... is the run's final one
    assert [j.status for j in groups["env.alpha=-1.0"]["jobs"]] == ["failed"]
    text = write(sweep, report(sweep))["markdown"].read_text()
    assert f"- {bad}: ValueError: env config: alpha=-1.0 is invalid" in text


def test_a_job_ray_loses_fails_alone(cluster):
    """A job whose worker dies is a failed job (the sweep fails at the end), not a lost sweep."""

    @ray.remote(max_retries=0)
    def crash():
        os._exit(3)

    cfg = OmegaConf.create({"hydra": {"job": {"name": "train"}}})
    lost = RayLauncher._result(crash.remote(), ["seed=1"], cfg)
    assert lost.status.name == "FAILED" and lost.overrides == ["seed=1"]
    with pytest.raises(ray.exceptions.WorkerCrashedError):
        _ = lost.return_value
    assert RayLauncher._result(ray.put("fine"), ["seed=0"], cfg) == "fine"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"num_cpus": 0}, "hydra.launcher.num_cpus=0 is invalid; expected a positive integer or null"),
        ({"num_cpus": 1.5}, "hydra.launcher.num_cpus=1.5 is invalid; expected a positive integer or null"),
        (
            {"remote": {"num_gpus": -1}},
            "hydra.launcher.remote.num_gpus=-1 is invalid; expected a number >= 0",
        ),
        ({"address": "auto", "num_cpus": 2}, "address='auto' joins a running one"),
    ],
)
def test_bad_launcher_values_are_refused(kwargs, message):
    with pytest.raises(RayLauncherError) as e:
        RayLauncher(**kwargs)
    assert message in str(e.value)


def test_bad_launcher_value_is_one_error_line_before_anything_is_written(tmp_path):
    proc = _train(tmp_path, "+launcher=ray", "hydra.launcher.num_cpus=0", "hydra.sweep.dir=sweep", *FLAGS)
    assert proc.returncode == 2, proc.stderr[-3000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr[-3000:]
    assert "hydra.launcher.num_cpus=0 is invalid; expected a positive integer or null" in lines[0]
    assert list(tmp_path.iterdir()) == []  # no sweep directory
