"""The commands' shared error reporting: bad input is one ``error:`` line and status 2, a bug
keeps its traceback, and the ``mammrl`` command names its sub-commands."""

import importlib
import os
import subprocess
import sys

import pytest

from mammrl.agents.checkpoint import CheckpointError
from mammrl.cli import EXIT_USAGE, command, main, user_errors
from mammrl.errors import UserError


def test_unknown_sub_command_is_an_error_listing_the_commands(capsys):
    assert main(["trian"]) == EXIT_USAGE == 2
    err = capsys.readouterr().err
    assert err.startswith("error: unknown command 'trian'") and "{bench,plan}" in err
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert main([]) == 2 and capsys.readouterr().err.startswith("error: no command given")
    assert main(["--help"]) == 0 and "usage: mammrl {bench,plan}" in capsys.readouterr().out


def test_the_installed_command_exits_2_without_a_traceback():
    proc = subprocess.run(
        [sys.executable, "-c", "import sys; from mammrl.cli import main; sys.exit(main())", "trian"],
        capture_output=True,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stderr.startswith("error: unknown command 'trian'")
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "exc",
    [
        ValueError("start contains NaN"),
        TypeError("q must be numeric"),
        FileNotFoundError("query file 'q.npz' does not exist"),
        CheckpointError("checkpoint 'run/last.pt' is corrupted"),
    ],
)
def test_user_errors_become_one_line_and_status_2(capsys, exc):
    def fails(argv):
        raise exc

    assert command(fails)([]) == 2
    assert capsys.readouterr().err == f"error: {exc}\n"


@pytest.mark.parametrize(
    "module, name",
    [
        ("mammrl.agents.checkpoint", "CheckpointError"),
        ("mammrl.training.config", "ConfigError"),
        ("mammrl.training.ray_launcher", "RayLauncherError"),
        ("mammrl.scene.layouts", "LayoutError"),
        ("mammrl.scene.spec", "SceneError"),
        ("mammrl.trajectory", "TrajectoryError"),
    ],
)
def test_the_project_user_errors_are_user_errors(capsys, module, name):
    """Each kind the project raises for bad input derives from UserError (a ValueError, so
    ``except ValueError`` still catches it) and is reported as one line with status 2."""
    cls = getattr(importlib.import_module(module), name)
    assert issubclass(cls, UserError) and issubclass(cls, ValueError) and UserError in user_errors()
    exc = cls(f"bad {name}")

    def fails(argv):
        raise exc

    assert command(fails)([]) == 2
    assert capsys.readouterr().err == f"error: bad {name}\n"


def test_recognising_a_user_error_imports_neither_torch_nor_the_agents():
    """The CLI tells a user error from a bug by its base class alone: a command refused before
    it loaded anything does not pay for importing torch to report it."""
    code = (
        "import sys\n"
        "from mammrl.cli import command\n"
        "from mammrl.errors import UserError\n"
        "def refused(argv):\n"
        "    raise UserError('checkpoint run/last.pt does not exist')\n"
        "status = command(refused)([])\n"
        "heavy = ('torch', 'torch.', 'mammrl.agents')\n"
        "loaded = sorted(m for m in sys.modules if m.startswith(heavy))\n"
        "print(status, loaded)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "2 []"
    assert proc.stderr == "error: checkpoint run/last.pt does not exist\n"


def test_a_bug_keeps_its_traceback():
    """A RuntimeError (from torch, say) or a KeyError is not bad input: it propagates."""

    def bug(argv):
        raise RuntimeError("CUDA error: an illegal memory access")

    with pytest.raises(RuntimeError, match="illegal memory access"):
        command(bug)([])
    with pytest.raises(KeyError):
        command(lambda argv: {}["x"])([])


def test_a_command_returns_its_status():
    assert command(lambda argv: 1)([]) == 1
    assert command(lambda argv: None)([]) == 0
