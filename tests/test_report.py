"""python -m mammrl.report: per-algorithm means, IQMs and probabilities of improvement over
seeds, with stratified-bootstrap intervals (rliable)."""

import csv
import json

import numpy as np
import pytest
import yaml

from mammrl.report import aggregate, bootstrap_ci, interval_estimates, main, probability_of_improvement


def test_bootstrap_interval():
    mean, lo, hi = bootstrap_ci([1.0, 2.0, 3.0, 4.0])
    assert mean == 2.5 and 1.0 <= lo < 2.5 < hi <= 4.0
    assert bootstrap_ci([0.7, 0.7]) == (0.7, 0.7, 0.7)
    assert bootstrap_ci([5.0]) == (5.0, 5.0, 5.0)
    assert np.isnan(bootstrap_ci([])[0])
    # independent check: the interval of a large normal sample is about mean +- 1.96 sd / sqrt(n)
    x = np.random.default_rng(1).normal(10.0, 2.0, 400)
    _, lo, hi = bootstrap_ci(list(x))
    assert (hi - lo) / 2 == pytest.approx(1.96 * x.std() / np.sqrt(len(x)), rel=0.1)


@pytest.fixture(autouse=True)
def few_resamples(monkeypatch):
    """1,000 bootstrap resamples instead of 10,000: the points do not depend on them."""
    import mammrl.report

    monkeypatch.setattr(mammrl.report, "REPS", 1000)


def _poi(x, y):
    """P(X > Y) over every pair of seeds, ties one half: the Mann-Whitney statistic by hand."""
    return np.mean([1.0 if a > b else 0.5 if a == b else 0.0 for a in x for b in y])


def test_iqm_and_probability_of_improvement_against_hand_values():
    x = [10.0, 1.0, 3.0, 2.0, 4.0]
    est = interval_estimates(x)
    assert est["mean"][0] == pytest.approx(4.0)
    assert est["iqm"][0] == pytest.approx(np.mean(sorted(x)[1:-1]))  # 25% trimmed from each end of 5
    for stat in est.values():
        assert stat[1] <= stat[0] <= stat[2]
    assert interval_estimates([2.0])["iqm"] == (2.0, 2.0, 2.0)
    for a, b in [([1, 2, 3], [2, 2, 2]), ([0.9, 0.95, 1.0], [0.8, 0.97]), ([3.0, 3.1], [2.0, 5.0, 1.0])]:
        point, lo, hi = probability_of_improvement(a, b)
        assert point == pytest.approx(_poi(a, b)) and lo <= point <= hi
        # for a cost, lower is better: P(a cost of X below one of Y)
        assert probability_of_improvement(a, b, higher_is_better=False)[0] == pytest.approx(_poi(b, a))
    assert probability_of_improvement([1.0, 1.0], [1.0]) == (0.5, 0.5, 0.5)


def _job(root, algo, seed, success, cost, done=True):
    job = root / algo / f"seed{seed}"
    job.mkdir(parents=True)
    (job / "config.yaml").write_text(yaml.safe_dump({"algo": {"name": algo}, "seed": seed}))
    rows = ["frames,episodes,updates,time_s,metric,value"]
    rows += [
        f"1000,10,100,1.0,eval/success_rate,{success / 2}",
        f"2000,20,200,2.0,eval/success_rate,{success}",
    ]
    rows += [f"2000,20,200,2.0,eval/path_cost,{cost}"]
    (job / "metrics.csv").write_text("\n".join(rows) + "\n")
    if done:
        (job / "done.json").write_text(json.dumps({"eval": {}}))


def _planner(out, name, success, cost, roughness=None, time_s=0.01):
    roughness = roughness or [1.0] * len(success)
    rows = [
        {
            "index": i,
            "success": ok,
            "cost": c if ok else None,
            "roughness": r if ok else None,
            "time_s": time_s,
            "reason": "",
        }
        for i, (ok, c, r) in enumerate(zip(success, cost, roughness, strict=True))
    ]
    (out / f"planner_{name}.json").write_text(json.dumps({"planner": name, "queries": rows}))


def _evaluation(root, name, attempts, planners):
    """An evaluation directory as ``mammrl.evaluate sweep=ROOT hydra.run.dir=ROOT/NAME`` writes it."""
    out = root / name
    out.mkdir()
    cfg = {"attempts": attempts, "final_approach": attempts > 1, "exact_moves": attempts > 1}
    (out / "config.yaml").write_text(yaml.safe_dump(cfg))
    for planner, args in planners.items():
        _planner(out, planner, *args)


def test_report_aggregates_seeds(tmp_path, capsys, monkeypatch):
    import mammrl.report

    # every figure checked below is a point estimate (or a one-seed interval): the intervals'
    # resample count does not change them, so 100 resamples instead of the module's 1,000
    monkeypatch.setattr(mammrl.report, "REPS", 100)
    for seed, (s, c) in enumerate([(0.9, 3.0), (0.95, 3.2), (1.0, 3.4)]):
        _job(tmp_path, "sac", seed, s, c)
    _job(tmp_path, "td3", 0, 0.8, 3.5)
    _job(tmp_path, "td3", 1, 0.0, 9.9, done=False)
    # four queries; PRM misses the last, so cost and the percentages are over the first three
    # (and over the queries the job solved)
    prm = ([1, 1, 1, 0], [2.0, 4.0, 6.0, 0.0])
    ref = ([1, 1, 1, 1], [1.0, 2.0, 3.0, 4.0])
    planners = {
        "prm": (*prm, [3.0] * 4),
        "reference": ref,
        "sac-seed0": ([1, 1, 1, 1], [1.0, 2.0, 3.0, 9.0], [0.5] * 4),  # 6/12 of PRM's cost
        "sac-seed1": ([1, 1, 0, 1], [1.5, 3.0, 0.0, 9.0], [0.5] * 4),  # 4.5/6 over queries 0, 1
        "sac-seed2": ([1, 1, 1, 1], [2.0, 4.0, 6.0, 9.0], [0.5] * 4),  # PRM's
        "td3-seed0": ([0, 1, 1, 0], [0.0, 4.0, 6.0, 0.0], [2.0] * 4),  # 10/10
    }
    _evaluation(tmp_path, "evaluate", 8, planners)
    _evaluation(tmp_path, "evaluate_paper", 1, {**planners, "sac-seed0": ([1, 0, 0, 0], [1.0] * 4)})
    groups = aggregate(tmp_path)
    sac, td3 = groups["sac"], groups["td3"]
    assert sac["stats"]["training"]["success"]["mean"][0] == pytest.approx(0.95)
    assert sac["stats"]["training"]["cost"]["mean"][0] == pytest.approx(3.2)
    assert sac["training"]["frames"] == [2000.0] * 3
    ev = sac["evaluations"]["evaluate"]
    assert ev["success"] == [1.0, 0.75, 1.0]
    assert ev["prm"] == pytest.approx([50.0, 75.0, 100.0])
    assert ev["reference"] == pytest.approx([100.0, 150.0, 200.0])
    assert ev["cost"] == pytest.approx([2.0, 2.25, 4.0])
    assert sac["evaluations"]["evaluate_paper"]["prm"][0] == pytest.approx(50.0)  # query 0 only
    assert sac["evaluations"]["evaluate_paper"]["success"][0] == 0.25
    assert td3["evaluations"]["evaluate"]["prm"] == [100.0] and td3["evaluations"]["evaluate"]["success"] == [
        0.5
    ]
    assert td3["stats"]["training"]["success"]["mean"] == (0.8, 0.8, 0.8)  # the unfinished seed is left out
    assert sac["stats"]["evaluate"]["prm"]["mean"][0] == pytest.approx(75.0)
    assert main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| sac | 3/3 | 0.950 [" in out and "| td3 | 1/2 |" in out and "Unfinished jobs" in out
    assert "the paper's procedure (one deterministic rollout)" in out
    assert "the evaluation's procedure (attempts=8" in out
    # PRM's own row: 100% of itself, 2x the reference over the queries both solved
    assert "| prm | - | 0.750 | - | 4.000 | - | 100.0 | - | 200.0 | - |" in out
    # every SAC seed beats td3's one finished seed on training success and cost
    assert "| sac | td3 | 1.00 [1.00, 1.00] | 1.00 [1.00, 1.00] |" in out
    with open(tmp_path / "report.csv") as f:
        rows = [r for r in csv.DictReader(f)]
    row = next(r for r in rows if (r["section"], r["group"], r["metric"]) == ("evaluate", "sac", "prm"))
    assert (row["seeds"], float(row["mean"])) == ("3", pytest.approx(75.0))
    poi = next(r for r in rows if r["group"] == "sac over td3" and r["metric"] == "improvement/roughness")
    assert float(poi["mean"]) == 1.0  # 0.5 against 2.0, lower is better
    for fig in ("fig8_learning_curves.png", "fig8_training_success.png"):
        assert (tmp_path / fig).read_bytes()[:4] == b"\x89PNG"
    assert main([str(tmp_path), "--baseline", "td3"]) == 0
    assert "| sac | td3 |" in capsys.readouterr().out
    assert main([str(tmp_path), "--baseline", "nope"]) == 2
    assert "--baseline 'nope' is not a group of this sweep" in capsys.readouterr().err


def test_failed_jobs_are_counted_and_listed_with_their_error(tmp_path, capsys):
    _job(tmp_path, "sac", 0, 0.9, 3.0)
    failed = tmp_path / "sac" / "seed1"
    (failed / ".hydra").mkdir(parents=True)  # failed before writing config.yaml and metrics.csv
    (failed / ".hydra" / "config.yaml").write_text(yaml.safe_dump({"algo": {"name": "sac"}, "seed": 1}))
    (failed / "failed.json").write_text(json.dumps({"error": "ConfigError: train.max_frames=-5 is invalid"}))
    groups = aggregate(tmp_path)
    assert [j.status for j in groups["sac"]["jobs"]] == ["finished", "failed"]
    assert main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| sac | 1/2 |" in out
    assert f"- {failed}: ConfigError: train.max_frames=-5 is invalid" in out


def test_report_bad_input(tmp_path, capsys):
    assert main([str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: sweep directory") and "does not exist" in err
    assert main([str(tmp_path)]) == 2  # exists but holds no jobs
    assert capsys.readouterr().err.startswith("error: no job directories")


def test_same_queries_columns_are_over_the_queries_every_planner_solved(tmp_path, capsys):
    """'% of PRM, same queries' and 'roughness, same queries': over the queries that every
    planner of the evaluation solved (here only query 1), not those any of them solved."""
    from mammrl.report import report

    _job(tmp_path, "sac", 0, 0.9, 3.0)
    _job(tmp_path, "sac", 1, 0.9, 3.0)
    planners = {
        "prm": ([1, 1, 1], [2.0, 4.0, 6.0], [3.0, 5.0, 7.0]),
        "reference": ([1, 1, 1], [1.0, 2.0, 3.0], [0.0, 0.0, 0.0]),
        "sac-seed0": ([1, 1, 0], [1.0, 2.0, 0.0], [0.5, 1.0, 0.0]),
        "sac-seed1": ([0, 1, 1], [0.0, 3.0, 3.0], [0.0, 2.0, 4.0]),
    }
    _evaluation(tmp_path, "evaluate", 8, planners)
    result = report(tmp_path)
    ev = result["groups"]["sac"]["evaluations"]["evaluate"]
    # query 1: sac-seed0 2.0 and sac-seed1 3.0 against PRM's 4.0; roughness 1.0 and 2.0
    assert ev["common_prm"] == pytest.approx([50.0, 75.0])
    assert ev["common_roughness"] == pytest.approx([1.0, 2.0])
    # over each seed's own queries with PRM and the reference instead: 3/6 and 6/10
    assert ev["prm"] == pytest.approx([50.0, 60.0])
    fixed = result["evaluations"]["evaluate"]
    assert fixed["common"].tolist() == [False, True, False]
    assert fixed["fixed"]["reference"]["common_prm"] == pytest.approx(50.0)
    assert fixed["fixed"]["prm"]["common_roughness"] == pytest.approx(5.0)
    assert main([str(tmp_path)]) == 0
    assert (
        "'same queries': over the 1 queries every planner of the evaluation solved" in capsys.readouterr().out
    )
