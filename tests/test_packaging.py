"""A regular (non-editable) install carries the configs: scenes load, a run trains and plans
outside the repository, and ``MAMMRL_CONF_DIR`` points both the scene loader and the Hydra
apps at another config tree."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
TINY = [
    "logger=none",
    "network.actor=[16]",
    "network.critic=[16]",
    "collector.num_envs=8",
    "collector.frames_per_batch=64",
    "collector.init_random_frames=64",
    "replay.batch_size=32",
    "replay.capacity=5000",
    "train.max_frames=128",
    "train.max_wall_time_s=null",
    "eval.num_queries=4",
    "eval.attempts=1",
    "env.max_steps=10",
    "train.compile=false",
]


def _run(python, *args, cwd, env=None, timeout=300):
    env = {**os.environ, "OMP_NUM_THREADS": "1", **(env or {})}
    env.pop("PYTHONPATH", None)
    return subprocess.run(
        [str(python), *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout
    )


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv with the mammrl wheel installed into it; its dependencies come from this
    environment's site-packages through a .pth file (so nothing is downloaded)."""
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "source"  # a copy, so that the build leaves nothing in the checkout
    ignore = shutil.ignore_patterns(
        ".*", "outputs", "multirun", "build", "site", "wandb", "*.egg-info", "__pycache__"
    )
    shutil.copytree(ROOT, source, ignore=ignore)
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", tmp, source],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert build.returncode == 0, build.stderr[-2000:]
    (wheel,) = tmp.glob("mammrl-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", venv], check=True, timeout=120)
    python = venv / "bin" / "python"
    site = Path(
        _run(
            python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])", cwd=tmp
        ).stdout.strip()
    )
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q", "--target", site, wheel],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert install.returncode == 0, install.stderr[-2000:]
    return python, tmp / "work"


def test_installed_package_loads_trains_and_plans_outside_the_repository(installed):
    python, work = installed
    work.mkdir()
    probe = "import mammrl, mammrl.scene as s; print(mammrl.__file__); print(s.load_scene('dual_arm').dof)"
    proc = _run(python, "-c", probe, cwd=work)
    assert proc.returncode == 0, proc.stderr[-2000:]
    where, dof = proc.stdout.split()
    assert str(python.parents[1]) in where and not where.startswith(str(ROOT / "mammrl"))
    assert dof == "6"
    proc = _run(python, "-m", "mammrl.train", *TINY, "hydra.run.dir=run", cwd=work)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (work / "run" / "done.json").is_file()
    # 0.1 rad apart with a free straight line: the final approach's one step solves it, whatever
    # this tiny policy learned, so the command must exit 0 with one solved query
    start, goal = "2.24 -1.67 2.14 1.72 -2.78 2.42", "2.34 -1.67 2.14 1.72 -2.78 2.42"
    proc = _run(python, "-m", "mammrl.plan", "run", "--start", start, "--goal", goal, cwd=work)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (query,) = json.loads(proc.stdout)["queries"]
    assert query["success"] and query["start"] == [float(x) for x in start.split()]
    assert query["path"][-1] == [float(x) for x in goal.split()]


def test_conf_dir_environment_variable_reaches_the_scene_loader_and_hydra(installed, tmp_path):
    python, _ = installed
    conf = tmp_path / "conf"
    shutil.copytree(ROOT / "conf", conf)
    scene = (conf / "scene" / "dual_arm.yaml").read_text().replace("name: dual_arm", "name: my_cell")
    (conf / "scene" / "my_cell.yaml").write_text(scene)
    env = {"MAMMRL_CONF_DIR": str(conf)}
    proc = _run(
        python,
        "-c",
        "from mammrl.scene import load_scene; print(load_scene('my_cell').name)",
        cwd=tmp_path,
        env=env,
    )
    assert proc.stdout.strip() == "my_cell", proc.stderr[-2000:]
    proc = _run(
        python, "-m", "mammrl.train", "scene=my_cell", *TINY, "hydra.run.dir=run", cwd=tmp_path, env=env
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "name: my_cell" in (tmp_path / "run" / "config.yaml").read_text()
    proc = _run(python, "-m", "mammrl.train", "scene=my_cell", *TINY, cwd=tmp_path)  # without it: unknown
    assert proc.returncode == 2 and "Could not find 'scene/my_cell'" in proc.stderr  # bad input: 2
