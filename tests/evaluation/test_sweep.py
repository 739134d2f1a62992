"""A sweep's jobs are grouped by every swept override but the seed, end to end."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import yaml
from hydra import compose, initialize_config_dir

from mammrl.evaluation.sweep import find_jobs
from mammrl.paths import conf_dir
from tests.training.test_sweeps import FLAGS


def _write_job(path: Path, overrides: list[str], config: dict, status: str | None = "done") -> None:
    (path / ".hydra").mkdir(parents=True)
    (path / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    (path / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config))
    if status == "done":
        (path / "config.yaml").write_text(yaml.safe_dump(config))
        (path / "done.json").write_text(json.dumps({"eval": {}}))
    elif status == "failed":
        (path / "failed.json").write_text(
            json.dumps({"error": "ValueError: env config: alpha=-1 is invalid"})
        )


def test_groups_are_the_swept_overrides_without_the_seed(tmp_path):
    for beta in (0.1, 0.2):
        for seed in (0, 1):
            ov = ["algo=sac", f"algo.beta={beta}", f"seed={seed}", "+launcher=local"]
            cfg = {"algo": {"name": "sac", "beta": beta}, "seed": seed}
            _write_job(tmp_path / f"b{beta}" / f"s{seed}", ov, cfg, "done" if seed == 0 else "failed")
    jobs = find_jobs(tmp_path)
    assert sorted((j.group, j.seed, j.status) for j in jobs) == [
        ("algo.beta=0.1", 0, "finished"),
        ("algo.beta=0.1", 1, "failed"),
        ("algo.beta=0.2", 0, "finished"),
        ("algo.beta=0.2", 1, "failed"),
    ]
    assert {j.error for j in jobs if j.status == "failed"} == {"ValueError: env config: alpha=-1 is invalid"}


def test_jobs_without_hydra_records_group_by_the_config_values_that_vary(tmp_path):
    """td3's own keys (policy_delay, ...) come with algo.name and do not make groups of their own."""
    for algo, extra in (("sac", {"beta": 0.2}), ("td3", {"policy_delay": 2})):
        for seed in (0, 1):
            job = tmp_path / algo / f"seed{seed}"
            job.mkdir(parents=True)
            cfg = {"algo": {"name": algo, **extra}, "seed": seed, "her": {"k": 4}}
            (job / "config.yaml").write_text(yaml.safe_dump(cfg))
    assert sorted({j.name for j in find_jobs(tmp_path)}) == [
        "sac-seed0",
        "sac-seed1",
        "td3-seed0",
        "td3-seed1",
    ]


def test_mini_sensitivity_sweep_end_to_end(tmp_path, monkeypatch):
    """sweeps/sweep/sensitivity.yaml cut to 2 x 2 values x 2 seeds, through Hydra's multirun,
    the evaluation and the report: four groups of two seeds each, none overwriting another.
    The report's intervals take 100 bootstrap resamples (10,000 by default): only the groups,
    their jobs and their rows are checked, and the resamples were most of the test's time."""
    import mammrl.report

    monkeypatch.setattr(mammrl.report, "REPS", 100)
    sweep = tmp_path / "sweep"
    flags = [f for f in FLAGS if not f.startswith("eval.num_queries")] + ["eval.num_queries=4"]
    cmd = [sys.executable, "-m", "mammrl.train", "--config-dir", "sweeps", "--multirun", "+sweep=sensitivity"]
    cmd += [f"hydra.sweep.dir={sweep}"]
    cmd += ["algo.beta=0.1,0.2", "her.k=2,4", "seed=0,1", *flags]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    root = Path(__file__).parents[2]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env, cwd=root)
    assert proc.returncode == 0, proc.stderr[-3000:]

    from mammrl.evaluate import run_evaluation
    from mammrl.report import report, write

    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                f"sweep={sweep}",
                "queries.num=2",
                "prm.n_samples=200",
                "reference.enabled=false",
                "logger.backend=none",
                "attempts=1",
                f"cache_dir={tmp_path / 'cache'}",
            ],
        )
    ev, _ = run_evaluation(cfg, sweep / "evaluate")
    expected = [f"algo.beta={b},her.k={k}" for b in (0.1, 0.2) for k in (2, 4)]
    assert set(ev.records) == {f"{g}-seed{s}" for g in expected for s in (0, 1)} | {"prm"}
    with open(sweep / "evaluate" / "table3.csv") as f:  # the names the report looks up
        assert {r["planner"] for r in csv.DictReader(f)} == set(ev.records)
    result = report(sweep)
    groups = result["groups"]
    assert sorted(groups) == expected
    for name, g in groups.items():
        beta, k = (float(part.split("=")[1]) for part in name.split(","))
        assert sorted(j.seed for j in g["jobs"]) == [0, 1]
        assert {(j.config["algo"]["beta"], j.config["her"]["k"]) for j in g["jobs"]} == {(beta, int(k))}
        assert len(g["training"]["success"]) == len(g["evaluations"]["evaluate"]["prm"]) == 2
    assert set(result["evaluations"]["evaluate"]["fixed"]) == {"prm"}  # not a job of the sweep
    text = write(sweep, result)["markdown"].read_text()
    for name in expected:
        assert f"| {name} | 2/2 |" in text
