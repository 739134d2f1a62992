"""The docs cannot rot: the site builds with --strict, and every command and code block of
the quickstart and the tutorials runs, in order, with tiny settings appended. Each command
runs in its own process, forked from a server that imported torch, torchrl and mammrl once
(tests/forkserver.py): the imports would otherwise be most of each command's time."""

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from tests.forkserver import ForkServer
from tests.training.test_train import TINY

ROOT = Path(__file__).resolve().parent.parent
PAGES = [
    "quickstart.md",
    "tutorials/reproduce-table3.md",
    "tutorials/sweeps.md",
    "tutorials/new-scene.md",
    "tutorials/planner-api.md",
    "tutorials/new-algorithm.md",
]
TINY_TRAIN = [o for o in TINY if not o.startswith("train.max_frames")] + [
    "train.max_frames=256",
    "eval.attempts=1",
]
LAUNCHERS = {"joblib": "JoblibLauncher", "local": "LocalLauncher", "slurm": "SlurmLauncher"}
TINY_EVAL = ["queries.num=3", "prm.n_samples=300", "reference.n_samples=300", "attempts=1"]


def _env():
    return {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": "osmesa", "NO_MKDOCS_2_WARNING": "1"}


def test_site_builds_strict(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=_env(),
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "site" / "tutorials" / "planner-api" / "index.html").is_file()


def blocks(page: str) -> list[tuple[str, str]]:
    text = (ROOT / "docs" / page).read_text()
    return re.findall(r"```(bash|python)\n(.*?)```", text, flags=re.S)


def tiny(cmd: list[str], cwd: Path) -> list[str]:
    """The documented command with tiny settings appended (later Hydra overrides win)."""
    module = cmd[2]
    if module == "mammrl.train" and "--multirun" in cmd and any(c.startswith("+launcher=") for c in cmd):
        # a rerun of the sweep through another launcher: every job would only be skipped as
        # finished, so compose it (launcher included) without launching; that a launched
        # rerun skips finished jobs is tests/training/test_sweeps.py's to show
        return [sys.executable, *[c for c in cmd[1:] if c != "--multirun"], "--cfg", "hydra"]
    cmd = [c.replace("device=cuda", "device=cpu") for c in cmd]
    if module == "mammrl.train":
        extra = list(TINY_TRAIN)
        if "--multirun" in cmd:
            extra += ["algo=sac", "seed=0"]
        return [sys.executable, *cmd[1:], *[e for e in extra if e]]
    if module == "mammrl.evaluate":
        return [sys.executable, *cmd[1:], *TINY_EVAL, f"cache_dir={cwd / 'cache'}"]
    return [sys.executable, *cmd[1:]]


@pytest.fixture(scope="module")
def servers(tmp_path_factory):
    """One fork server for the shell lines (MUJOCO_GL=osmesa, as render needs) and one for
    the python blocks (MUJOCO_GL=disable); MuJoCo reads MUJOCO_GL when it is imported."""
    logs = tmp_path_factory.mktemp("docs_logs")
    made = {
        "bash": ForkServer(_env(), logs / "bash"),
        "python": ForkServer({**_env(), "MUJOCO_GL": "disable"}, logs / "python"),
    }
    yield made
    for server in made.values():
        server.close()


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    work = tmp_path_factory.mktemp("docs")
    (work / "outputs").mkdir()
    (work / "sweeps").symlink_to(ROOT / "sweeps")
    return work


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES)
def test_tutorial_runs(page, workdir, servers):
    assert blocks(page), f"{page} has no code blocks"
    for kind, code in blocks(page):
        if kind == "bash":
            for line in code.strip().splitlines():
                cmd = shlex.split(line)
                assert cmd[:2] == ["python", "-m"], f"{page}: unexpected command {line!r}"
                run = tiny(cmd, workdir)
                assert run[0] == sys.executable
                proc = servers["bash"].run(run[1:], workdir)
                if "--cfg" in run:  # composed only: the launcher the line names is the one set up
                    launcher = {
                        "joblib": "JoblibLauncher",
                        "local": "LocalLauncher",
                        "slurm": "SlurmLauncher",
                    }
                    name = next(c for c in cmd if c.startswith("+launcher=")).split("=")[1]
                    assert proc.returncode == 0 and launcher[name] in proc.stdout, proc.stderr[-3000:]
                    continue
                if cmd[2] == "mammrl.plan" and proc.returncode == 1:
                    # a tiny run rarely solves the query: exit 1 with the JSON written, as documented
                    out = json.loads((workdir / cmd[cmd.index("--out") + 1]).read_text())
                    assert not all(q["success"] for q in out["queries"])
                    continue
                if cmd[2] == "mammrl.render" and "--path" in cmd:
                    src = json.loads((workdir / cmd[cmd.index("--path") + 1]).read_text())
                    if src["queries"][0]["path"] is None:  # nothing to animate: a clear refusal
                        assert proc.returncode == 2 and "has no path (planning failed" in proc.stderr
                        continue
                assert proc.returncode == 0, f"{page}: {line}\n{proc.stderr[-3000:]}"
        else:
            code = re.sub(r"n_samples=\d+", "n_samples=300", code)  # a tiny roadmap
            proc = servers["python"].run(["-c", code], workdir)
            assert proc.returncode == 0, f"{page}: python block failed\n{proc.stderr[-3000:]}"
