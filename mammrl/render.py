"""``python -m mammrl.render``: draw a scene at a configuration (PNG) or animate a path (GIF).

MuJoCo's offscreen renderer on the scene's MJCF model; works without a GPU through OSMesa
(``MUJOCO_GL=osmesa``, set here unless the caller chose another backend; Debian's
libosmesa6 must be installed, which ``make`` does). Renderers are closed explicitly.

    python -m mammrl.render --scene dual_arm --q "0 -1.57 1.57 0 -1.57 1.57" --out scene.png
    python -m mammrl.render --path paths.json --index 0 --out path.gif   # from mammrl.plan
"""

from __future__ import annotations

import os

if os.environ.get("MUJOCO_GL", "disable") == "disable":
    os.environ["MUJOCO_GL"] = "osmesa"

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

# Import torch and everything built on it *before* any OSMesa context exists: Mesa's
# llvmpipe and triton's LLVM clash, and importing triton after the context segfaults.
from mammrl.planners.metrics import resample_arc_length  # noqa: E402
from mammrl.planners.result import path_cost  # noqa: E402
from mammrl.scene import load_scene  # noqa: E402

__all__ = ["SceneRenderer", "main"]


class SceneRenderer:
    """Renders configurations of a scene; use as a context manager (closes the renderer)."""

    def __init__(self, scene, width: int = 640, height: int = 480, camera: str = "overview"):
        import mujoco
        from dm_control import mjcf

        self.scene, self.camera = scene, camera
        self.physics = mjcf.Physics.from_mjcf_model(scene.mjcf_model())
        self.model, self.data = self.physics.model.ptr, self.physics.data.ptr
        names = [n.replace("/", "_") for n in scene.joint_names]
        self._adr = np.array(
            [
                self.model.jnt_qposadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n)]
                for n in names
            ]
        )
        self._renderer = mujoco.Renderer(self.model, height=height, width=width)

    def render(self, q) -> np.ndarray:
        """(H, W, 3) uint8 image of the scene at configuration q (dof,)."""
        import mujoco

        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape != (self.scene.dof,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be {self.scene.dof} finite numbers, got {q.tolist()}")
        self.data.qpos[self._adr] = q
        mujoco.mj_forward(self.model, self.data)
        self._renderer.update_scene(self.data, camera=self.camera)
        return self._renderer.render().copy()

    def render_path(self, path: np.ndarray, step: float = 0.05) -> list[np.ndarray]:
        """Frames along a path (L, dof), one every ``step`` rad of joint-space length."""
        n = max(3, int(np.ceil(path_cost(path) / step)) + 1)
        return [self.render(q) for q in resample_arc_length(path, n)]

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def save_png(image: np.ndarray, out: Path) -> Path:
    from PIL import Image

    Image.fromarray(image).save(out)
    return out


def save_gif(frames: list[np.ndarray], out: Path, fps: int = 20) -> Path:
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mammrl.render", description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", default="dual_arm")
    p.add_argument("--q", help="a configuration: dof numbers separated by spaces or commas")
    p.add_argument("--path", type=Path, help="a JSON file written by mammrl.plan (or a list of waypoints)")
    p.add_argument("--index", type=int, default=0, help="which query of --path")
    p.add_argument("--out", type=Path, required=True, help=".png for --q, .gif for --path")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--fps", type=int, default=20)
    a = p.parse_args(argv)
    if (a.q is None) == (a.path is None):
        p.error("give exactly one of --q and --path")
    scene = load_scene(a.scene)
    with SceneRenderer(scene, a.width, a.height) as renderer:
        if a.q is not None:
            q = [float(x) for x in a.q.replace(",", " ").split()]
            save_png(renderer.render(q), a.out)
        else:
            data = json.loads(a.path.read_text())
            waypoints = data["queries"][a.index]["path"] if isinstance(data, dict) else data
            if waypoints is None:
                p.error(f"query {a.index} of {a.path} has no path (planning failed)")
            save_gif(renderer.render_path(np.asarray(waypoints, dtype=np.float64)), a.out, a.fps)
    print(a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
