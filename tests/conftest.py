"""Shared fixtures. MuJoCo never renders in tests unless a test asks for it."""

import os

os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("WANDB_MODE", "offline")
if os.environ.get("PYTEST_XDIST_WORKER"):  # `make test` runs one worker per core: one thread each
    os.environ["OMP_NUM_THREADS"] = "1"  # also for the commands the tests start

import pytest  # noqa: E402
import torch  # noqa: E402

if os.environ.get("PYTEST_XDIST_WORKER"):
    torch.set_num_threads(1)

from mammrl.scene import load_scene  # noqa: E402

SCENES = [
    "dual_arm",
    "dual_arm_free",
    "dual_arm_4dof",
    "triple_arm",
    "quad_arm",
    "hex_arm",
    "dual_arm_layouts",
    "dual_ur5e",
    "dual_panda",
    "dual_arm_moving",
    "triple_arm_moving",
    "workcells",
]

# Lines that tests want in the run's summary (for example, checker agreement rates). Each
# test's lines travel with its report, so that they reach the summary from xdist's workers.
REPORT: list[str] = []
_SUMMARY: list[str] = []


#: The tests that take longest (each starts processes, a cluster or a compile): run first, so
#: that with one worker per core (``make test``) the others fill in around them instead of
#: one of them ending the run alone.
LONGEST = (
    "tests/training/test_ray_sweep.py::",
    "tests/agents/test_algorithms.py::test_compiled_losses_match_eager_and_compile_once",
    "tests/training/test_sweeps.py::",
    "tests/test_docs.py::test_tutorial_runs",
    "tests/test_packaging.py::",
    "tests/evaluation/test_sweep.py::",
)


def pytest_collection_modifyitems(config, items):
    items.sort(key=lambda item: not item.nodeid.startswith(LONGEST))  # stable: the rest keep their order


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    while REPORT:
        report.user_properties.append(("mammrl", REPORT.pop(0)))


def pytest_runtest_logreport(report):
    _SUMMARY.extend(line for key, line in report.user_properties if key == "mammrl")


def pytest_terminal_summary(terminalreporter):
    if _SUMMARY:
        terminalreporter.section("mammrl figures")
        for line in _SUMMARY:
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
