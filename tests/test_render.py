"""Rendering without a GPU (OSMesa): a frame is not blank, a path animates."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

HOME = [0.0, -1.5707963, 1.5707963]


def _render(*args):
    env = {**os.environ, "MUJOCO_GL": "osmesa", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "mammrl.render", *args], capture_output=True, text=True, env=env, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    return proc


def test_frame_is_not_blank_and_follows_the_configuration(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    _render("--q", " ".join(map(str, HOME + HOME)), "--out", str(a), "--width", "160", "--height", "120")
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


def test_bad_arguments(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "osmesa"}
    proc = subprocess.run(
        [sys.executable, "-m", "mammrl.render", "--q", "0 0", "--out", str(tmp_path / "x.png")],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert proc.returncode != 0 and "q must be 6 finite numbers, got [0.0, 0.0]" in proc.stderr
    with pytest.raises(subprocess.CalledProcessError):
        subprocess.run(
            [sys.executable, "-m", "mammrl.render", "--out", "x.png"],
            check=True,
            capture_output=True,
            env=env,
            timeout=300,
        )
