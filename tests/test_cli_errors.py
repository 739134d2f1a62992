"""Bad input to the commands (train, evaluate, bench, report) is one ``error:`` line naming the
value and what was expected, status 2, and leaves nothing behind (issue 23)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from mammrl.cli import main as mammrl_main
from mammrl.paths import conf_dir

ROOT = Path(__file__).resolve().parents[1]


def _command(cwd: Path, module: str, *args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)},
        timeout=timeout,
    )


def _one_error_line(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert proc.stderr.startswith("error: ") and len(proc.stderr.splitlines()) == 1, proc.stderr[-2000:]
    return proc.stderr


def _evaluate_cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return compose("evaluate", overrides=["logger.backend=none", *overrides])


# --------------------------------------------------------------------------- Hydra's own errors


@pytest.mark.parametrize(
    "module,override,options",
    [
        ("mammrl.train", "scene=nonexistent", ["dual_arm", "dual_arm_layouts", "hex_arm"]),
        ("mammrl.train", "algo=nonexistent", ["sac", "sac_no_entropy", "td3"]),
        ("mammrl.evaluate", "scene=nonexistent", ["dual_arm", "triple_arm"]),
    ],
)
def test_an_unknown_config_choice_is_bad_input(tmp_path, module, override, options):
    """Hydra reports these over several lines with status 1; the README promises 2."""
    proc = _command(tmp_path, module, override, "hydra.run.dir=out")
    err = _one_error_line(proc)
    group = override.split("=")[0]
    assert f"Could not find '{group}/nonexistent'" in err and f"options in '{group}':" in err
    assert all(name in err for name in options) and "Config search path" not in err
    assert not (tmp_path / "out").exists()


def test_a_typo_in_a_key_is_bad_input(tmp_path):
    err = _one_error_line(_command(tmp_path, "mammrl.train", "train.max_framez=5", "hydra.run.dir=out"))
    assert "Could not override 'train.max_framez'" in err and "+train.max_framez=5" in err
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- evaluate


@pytest.mark.parametrize(
    "override,message",
    [
        ("queries.num=-3", "queries.num=-3 is invalid; expected an integer >= 1"),
        ("queries.num=0", "queries.num=0 is invalid; expected an integer >= 1"),
        ("queries.num=1.5", "queries.num=1.5 is invalid; expected an integer >= 1"),
        ("queries.per_layout=0", "queries.per_layout=0 is invalid; expected an integer >= 1"),
        ("workers=0", "workers=0 is invalid; expected an integer >= 1"),
        ("figures.paths=-1", "figures.paths=-1 is invalid; expected an integer >= 0"),
        ("validate_step=0", "validate_step=0 is invalid; expected a positive number"),
    ],
)
def test_evaluate_refuses_bad_counts_before_anything_is_written(tmp_path, override, message):
    from mammrl.evaluate import run_evaluation

    with pytest.raises(ValueError, match=message):
        run_evaluation(_evaluate_cfg(override), tmp_path / "eval")
    assert not (tmp_path / "eval").exists()


def test_evaluate_command_with_no_queries_is_one_line_and_leaves_no_directory(tmp_path):
    for num in ("0", "-3"):
        err = _one_error_line(
            _command(tmp_path, "mammrl.evaluate", f"queries.num={num}", "hydra.run.dir=out")
        )
        assert f"queries.num={num} is invalid; expected an integer >= 1" in err
        assert not (tmp_path / "out").exists()


def test_evaluate_checks_a_run_for_metrics_before_planning(tmp_path, tiny_run, monkeypatch):
    """A run directory without metrics.csv (the training figures read it) is refused before any
    planner runs, not after Table 3 is written."""
    import mammrl.evaluation.core
    from mammrl.evaluate import run_evaluation

    run = Path(shutil.copytree(tiny_run, tmp_path / "run"))
    (run / "metrics.csv").unlink()
    cfg = _evaluate_cfg(f"runs.sac={run}", "queries.num=2", "prm.enabled=false", "reference.enabled=false")
    planned = []
    real = mammrl.evaluation.core.evaluate_planners
    monkeypatch.setattr(
        mammrl.evaluation.core, "evaluate_planners", lambda *a, **k: planned.append(1) or real(*a, **k)
    )
    with pytest.raises(FileNotFoundError, match=rf"runs.sac='{run}' has no metrics.csv"):
        run_evaluation(cfg, tmp_path / "eval")
    assert not planned and not (tmp_path / "eval").exists()
    missing = _evaluate_cfg(f"runs.sac={tmp_path / 'typo'}", "queries.num=2")
    with pytest.raises(
        FileNotFoundError, match=r"runs.sac='.*typo' does not exist; expected a run directory"
    ):
        run_evaluation(missing, tmp_path / "eval")


def test_a_run_of_other_geometry_names_what_differs(tmp_path, tiny_run):
    """Same scene name, the bar moved 1 cm up: the error names the field and both values."""
    from mammrl.evaluate import run_evaluation

    cfg = _evaluate_cfg(
        f"runs.sac={tiny_run}", "queries.num=2", "prm.enabled=false", "reference.enabled=false"
    )
    assert cfg.scene.obstacles[0].name == "bar" and list(cfg.scene.obstacles[0].center) == [0.25, 0.18, 0.5]
    OmegaConf.update(
        cfg,
        "scene.obstacles",
        [{**cfg.scene.obstacles[0], "center": [0.25, 0.18, 0.51]}, cfg.scene.obstacles[1]],
    )
    with pytest.raises(ValueError) as err:
        run_evaluation(cfg, tmp_path / "eval")
    message = str(err.value)
    assert "another geometry of scene 'dual_arm'" in message and "not 'dual_arm'" not in message
    # the one field that differs, the run's value first, and nothing else
    diff = "obstacles[0] (bar).center: [0.25, 0.18, 0.5] vs [0.25, 0.18, 0.51]"
    assert f"(the run's vs the evaluation's: {diff}) (transfer=true" in message
    assert not (tmp_path / "eval").exists()


def test_scene_differences_against_hand_listed_fields():
    from mammrl.scene import load_scene_spec, scene_differences

    a, b = load_scene_spec("dual_arm"), load_scene_spec("dual_arm_4dof")
    assert scene_differences(a, a) == []
    got = scene_differences(a, b, ("the run's", "this"))
    assert got[:5] == [
        "name: 'dual_arm' vs 'dual_arm_4dof'",
        "arm_types['omx3']: only in the run's",
        "arm_types['omx4']: only in this",
        "arms[0] (arm1).type: 'omx3' vs 'omx4'",
        "arms[1] (arm2).type: 'omx3' vs 'omx4'",
    ]
    free = scene_differences(a, load_scene_spec("dual_arm_free"))
    assert free == ["name: 'dual_arm' vs 'dual_arm_free'", "obstacles: 2 ['bar', 'floor'] vs 1 ['floor']"]


# --------------------------------------------------------------------------- train


def test_resume_of_a_directory_that_is_not_a_run_leaves_it_as_it_was(tmp_path):
    """Hydra makes its train.log in the resumed directory before the run is read: a refused
    resume removes it again."""
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "todo.txt").write_text("not a run\n")
    err = _one_error_line(_command(tmp_path, "mammrl.train", f"resume={notes}"))
    assert "checkpoint" in err and str(notes) in err
    assert sorted(p.name for p in notes.iterdir()) == ["todo.txt"]
    assert (notes / "todo.txt").read_text() == "not a run\n"


def test_a_refused_resume_keeps_a_train_log_that_was_there(tmp_path):
    from mammrl.cli import remove_if_only_hydra

    run = tmp_path / "run"
    run.mkdir()
    (run / "notes.txt").write_text("x")
    (run / "train.log").write_text("")
    os.utime(run / "train.log", (0, 0))  # made long before this process
    remove_if_only_hydra(run)
    assert sorted(p.name for p in run.iterdir()) == ["notes.txt", "train.log"]


# --------------------------------------------------------------------------- bench and report


@pytest.mark.parametrize(
    "argv,message",
    [
        (["layouts", "--layouts", "0"], "error: --layouts 0 is invalid; expected an integer >= 1\n"),
        (["layouts", "--layouts", "-3"], "error: --layouts -3 is invalid; expected an integer >= 1\n"),
        (["layouts", "--batch", "0"], "error: --batch 0 is invalid; expected an integer >= 1\n"),
        (
            ["env", "--sizes", "abc"],
            "error: --sizes 'abc' is invalid; expected comma-separated integers >= 1",
        ),
        (
            ["env", "--sizes", "1,0"],
            "error: --sizes '1,0' is invalid; expected comma-separated integers >= 1",
        ),
    ],
)
def test_bench_refuses_bad_counts_naming_the_option(capsys, argv, message):
    assert mammrl_main(["bench", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and len(err.splitlines()) == 1


def test_bench_layouts_run_refuses_a_bad_count():
    from mammrl.bench import layouts

    with pytest.raises(ValueError, match=r"layouts=0 is invalid; expected an integer >= 1"):
        layouts.run(layouts=0)


def test_report_of_a_file_says_it_is_not_a_directory(tmp_path, capsys):
    from mammrl.report import main as report_main

    (tmp_path / "table3.csv").write_text("planner\n")
    assert report_main([str(tmp_path / "table3.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: sweep directory '{tmp_path / 'table3.csv'}' is a file, not a directory")
    assert "does not exist" not in err and len(err.splitlines()) == 1
