"""Rendering without a GPU (OSMesa): a frame is not blank, a path animates. Every command runs
in its own process, forked from one that imported torch and mammrl once (tests/forkserver.py)."""

import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.forkserver import ForkServer

HOME = [0.0, -1.5707963, 1.5707963]
ROOT = Path(__file__).resolve().parent.parent
SERVER: list[ForkServer] = []  # the module's fork server, while its tests run


@pytest.fixture(scope="module", autouse=True)
def _server(tmp_path_factory):
    """One fork server for the module's render commands (MuJoCo reads MUJOCO_GL at import)."""
    env = {**os.environ, "MUJOCO_GL": "osmesa", "OMP_NUM_THREADS": "1"}
    SERVER.append(ForkServer(env, tmp_path_factory.mktemp("render_logs")))
    yield
    SERVER.pop().close()


def _run_render(*args) -> subprocess.CompletedProcess:
    """``python -m mammrl.render ARGS`` in its own process, output captured."""
    return SERVER[0].run(["-m", "mammrl.render", *args], ROOT, timeout=300)


def _render(*args):
    proc = _run_render(*args)
    assert proc.returncode == 0, proc.stderr
    return proc


def test_frame_is_not_blank_and_follows_the_configuration(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    home = _render(
        "--q", " ".join(map(str, HOME + HOME)), "--out", str(a), "--width", "160", "--height", "120"
    )
    assert home.stderr == ""  # a valid configuration: no warning
    _render(
        "--q",
        " ".join(map(str, [1.0, -2.5, 2.2] + HOME)),
        "--out",
        str(b),
        "--width",
        "160",
        "--height",
        "120",
    )
    img_a, img_b = np.asarray(Image.open(a)), np.asarray(Image.open(b))
    assert img_a.shape == (120, 160, 3)
    assert img_a.std() > 20 and len(np.unique(img_a.reshape(-1, 3), axis=0)) > 50  # a scene, not a blank
    assert np.abs(img_a.astype(int) - img_b.astype(int)).mean() > 1  # the arm moved


def test_path_animation(tmp_path):
    path = [HOME + HOME, [0.8] + HOME[1:] + HOME]
    src = tmp_path / "plan.json"
    src.write_text(json.dumps({"queries": [{"path": path}]}))
    out = tmp_path / "path.gif"
    _render("--path", str(src), "--out", str(out), "--width", "96", "--height", "72")
    gif = Image.open(out)
    assert gif.n_frames >= 16  # 0.8 rad at one frame per 0.05 rad


def _render_fails(*args):
    proc = _run_render(*args)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    return proc.stderr


def test_bad_arguments(tmp_path):
    out = str(tmp_path / "x.png")
    err = _render_fails("--q", "0 0", "--out", out)
    assert err == "error: --q must be 6 finite numbers (one per joint of dual_arm), got [0.0, 0.0]\n"
    assert "usage:" in _render_fails("--out", out)  # neither --q nor --path: argparse's status 2


def test_index_out_of_range_names_the_index_and_the_paths(tmp_path):
    src = tmp_path / "plan.json"
    src.write_text(json.dumps({"queries": [{"path": [HOME + HOME, [0.8] + HOME[1:] + HOME]}]}))
    err = _render_fails("--path", str(src), "--index", "5", "--out", str(tmp_path / "p.gif"))
    assert err == f"error: --index 5 is out of range: {src} holds 1 path(s) (indices 0 to 0)\n"


def test_invalid_configuration_is_drawn_with_a_warning(tmp_path):
    """Outside the limits (which joints) and in collision (which boxes): warned, still drawn."""
    q = [-2.6] + HOME[1:] + [0.0, -1.5707963, 2.7]  # limits: +-140 deg and [45, 150] deg
    proc = _render("--q", " ".join(map(str, q)), "--out", str(tmp_path / "q.png"), "--width", "64")
    assert proc.stderr.splitlines() == [
        "warning: --q is outside the joint limits: arm1/F0 = -2.6 not in (-2.443, 2.443), "
        "arm2/F2 = 2.7 not in (0.7854, 2.618); drawn anyway",
        "warning: --q is in collision: arm2/gripper with floor; drawn anyway",
    ]
    assert Image.open(tmp_path / "q.png").size == (64, 480)
    bar = [0.624] + HOME[1:] + HOME  # inside the limits, arm1's gripper in the bar
    proc = _render("--q", " ".join(map(str, bar)), "--out", str(tmp_path / "bar.png"), "--width", "64")
    assert proc.stderr.splitlines() == ["warning: --q is in collision: arm1/gripper with bar; drawn anyway"]


def _documented_configurations():
    """Every ``mammrl.render --q "..."`` example of the README and the docs."""
    found = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        for q in re.findall(r'python -m mammrl\.render .*--q "([^"]+)"', page.read_text()):
            found.append((page.relative_to(ROOT).as_posix(), [float(x) for x in q.split()]))
    return found


def test_documented_render_examples_are_valid_configurations():
    from mammrl.scene import load_scene

    scene = load_scene("dual_arm")
    examples = _documented_configurations()
    assert "README.md" in [page for page, _ in examples]
    for page, q in examples:
        assert bool(scene.is_valid(q)), (page, q, scene.colliding_pairs(q))


def test_trajectory_plays_at_real_time_as_mp4(tmp_path):
    """One frame per 1/fps s of the timed trajectory: an MP4 of duration x fps frames (+1 for
    the end), whose last frame shows the arm moved."""
    import imageio.v2 as imageio

    from mammrl.scene import load_scene
    from mammrl.trajectory import retime, trajectory_file

    scene = load_scene("dual_arm")
    raised = [0.0, -2.0, 1.0]  # both arms up: arm1 turns freely
    traj = retime(scene, np.array([raised + raised, [0.8] + raised[1:] + raised]))
    src = tmp_path / "traj.json"
    src.write_text(json.dumps(trajectory_file(scene, [traj])))
    out = tmp_path / "plan.mp4"
    _render("--trajectory", str(src), "--out", str(out), "--width", "96", "--height", "72", "--fps", "25")
    frames = [f for f in imageio.get_reader(out)]
    assert len(frames) == len(np.arange(0.0, traj.duration, 1 / 25)) + 1
    assert frames[0].shape == (72, 96, 3)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1
    err = _render_fails("--trajectory", str(src), "--out", str(tmp_path / "x.png"))
    assert err == f"error: --out {str(tmp_path / 'x.png')!r}: a trajectory plays as .mp4 or .gif\n"


def test_layouts_are_drawn_and_several_paths_play_side_by_side(tmp_path):
    """A layout scene draws the given layout (the post moves in the picture), and a plan file's
    queries play side by side, each in its own layout."""
    post_left = [0.17, 0.12, 0.5, 0.08, 0.08, 1.0, 0, 0, 0, 0.25, 0.175, 0.55, 0.04, 0.7, 0.04, 0, 0, 0]
    post_right = [0.33, 0.24, 0.5, 0.08, 0.08, 1.0, 0, 0, 0, 0.25, 0.175, 0.55, 0.04, 0.7, 0.04, 0, 0, 0]
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    q = " ".join(map(str, HOME + HOME))
    size = ["--width", "120", "--height", "90"]
    for lay, out in ((post_left, a), (post_right, b)):
        _render(
            "--scene",
            "dual_arm_layouts",
            "--q",
            q,
            "--obstacles",
            " ".join(map(str, lay)),
            "--out",
            str(out),
            *size,
        )
    diff = np.abs(np.asarray(Image.open(a)).astype(int) - np.asarray(Image.open(b)).astype(int)).mean()
    assert diff > 1  # the same arms, another layout
    path = [HOME + HOME, [0.6] + HOME[1:] + HOME]
    src = tmp_path / "plan.json"
    src.write_text(
        json.dumps(
            {
                "queries": [
                    {"path": path, "obstacles": [post_left[:9], post_left[9:]]},
                    {
                        "path": path[:1] + [[0.3] + HOME[1:] + HOME],
                        "obstacles": [post_right[:9], post_right[9:]],
                    },
                ]
            }
        )
    )
    out = tmp_path / "both.gif"
    _render("--scene", "dual_arm_layouts", "--path", str(src), "--index", "0", "1", "--out", str(out), *size)
    gif = Image.open(out)
    assert gif.size == (240, 90) and gif.n_frames >= 12  # two panels; the longer path's frames
    err = _render_fails("--scene", "dual_arm_layouts", "--q", q, "--obstacles", "1 2 3", "--out", str(a))
    assert "--obstacles must be 18 numbers (9 per randomised obstacle ['post', 'beam']" in err
