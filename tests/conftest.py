"""Shared fixtures. MuJoCo never renders in tests unless a test asks for it."""

import os

os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("WANDB_MODE", "offline")

import pytest  # noqa: E402
import torch  # noqa: E402

from mammrl.scene import load_scene  # noqa: E402

SCENES = [
    "dual_arm",
    "dual_arm_free",
    "dual_arm_4dof",
    "triple_arm",
    "quad_arm",
    "hex_arm",
    "dual_arm_layouts",
]

# Lines that tests want in the run's summary (for example, checker agreement rates).
REPORT: list[str] = []


def pytest_terminal_summary(terminalreporter):
    if REPORT:
        terminalreporter.section("mammrl figures")
        for line in REPORT:
            terminalreporter.write_line(line)


@pytest.fixture(scope="session")
def dual_arm():
    return load_scene("dual_arm")


@pytest.fixture(scope="session")
def dual_arm64():
    return load_scene("dual_arm", dtype=torch.float64)


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """One tiny trained dual_arm run directory (128 frames), shared by every test module that
    needs a run to plan or evaluate with: read it, and copy it to change it."""
    from mammrl.training.loop import train
    from tests.training.test_train import config

    run = tmp_path_factory.mktemp("tiny") / "run"
    train(config("train.max_frames=128", "eval.every_frames=1000000"), run)
    return run
