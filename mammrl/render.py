"""``python -m mammrl.render``: draw a scene at a configuration (PNG), animate a path (GIF),
or play a timed trajectory at real time (MP4 or GIF).

MuJoCo's offscreen renderer on the scene's MJCF model; works without a GPU through OSMesa
(``MUJOCO_GL=osmesa``, set here unless the caller chose another backend; Debian's
libosmesa6 must be installed, which ``make`` does). Renderers are closed explicitly.

    python -m mammrl.render --scene dual_arm --q "0 -1.57 1.57 0 -1.57 1.57" --out scene.png
    python -m mammrl.render --path paths.json --index 0 --out path.gif   # from mammrl.plan
    python -m mammrl.render --trajectory traj.json --out plan.mp4        # plan --trajectory
    python -m mammrl.render --moving-run RUN --index 3 --out plan.mp4    # among moving obstacles

On a scene with randomised obstacles ``--obstacles`` (K x 9 numbers) draws that layout; a
path from ``mammrl.plan`` is drawn in its own query's layout. ``--index`` may name several
queries of a path file: their animations play side by side (each in its own layout).
"""

from __future__ import annotations

import os

if os.environ.get("MUJOCO_GL", "disable") == "disable":
    os.environ["MUJOCO_GL"] = "osmesa"

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

# Import torch and everything built on it *before* any OSMesa context exists: Mesa's
# llvmpipe and triton's LLVM clash, and importing triton after the context segfaults.
import torch  # noqa: E402

from mammrl.cli import command, vector  # noqa: E402
from mammrl.planners.metrics import resample_arc_length  # noqa: E402
from mammrl.planners.result import path_cost  # noqa: E402
from mammrl.scene import Scene, load_scene  # noqa: E402
from mammrl.validation import read_json  # noqa: E402

__all__ = ["SceneRenderer", "configuration_problems", "load_waypoints", "main", "timed_plan_frames"]


class SceneRenderer:
    """Renders configurations of a scene; use as a context manager (closes the renderer)."""

    def __init__(self, scene, width: int = 640, height: int = 480, camera: str = "overview"):
        import mujoco
        from dm_control import mjcf

        from mammrl.scene.mjcf import qpos_addresses

        self.scene, self.camera = scene, camera
        self.physics = mjcf.Physics.from_mjcf_model(scene.mjcf_model())
        self.model, self.data = self.physics.model.ptr, self.physics.data.ptr
        self._adr = qpos_addresses(self.model, scene.joint_names)
        self._renderer = mujoco.Renderer(self.model, height=height, width=width)

    def render(self, q, moved: np.ndarray | None = None) -> np.ndarray:
        """(H, W, 3) uint8 image of the scene at configuration q (dof,); ``moved``: the layout
        rows (K, 9) where the scene's moving obstacles are now (their centres are drawn there)."""
        import mujoco

        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape != (self.scene.dof,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be {self.scene.dof} finite numbers, got {q.tolist()}")
        if moved is not None:
            space = self.scene.layouts
            for row in space.moving:
                gid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, space.names[row])
                self.model.geom_pos[gid] = np.asarray(moved)[row, 0:3]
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


def timed_plan_frames(
    renderer: SceneRenderer, path, times, phase, layout=None, fps: int = 30
) -> list[np.ndarray]:
    """Frames at real time of a timed plan among moving obstacles (phases ``phase`` (K,)): the
    arms on the plan's rest-to-rest moves, the obstacles where they are at each instant."""
    from mammrl.trajectory import timed_trajectory

    traj = timed_trajectory(renderer.scene, path, times, dt=1.0 / fps)
    qs = trajectory_frames(traj, fps)
    t = np.append(np.arange(0.0, traj.duration, 1.0 / fps), traj.duration)
    rows = renderer.scene.obstacles_at(t, np.tile(phase, (len(t), 1)), layout)
    return [renderer.render(q, moved=r) for q, r in zip(qs, rows, strict=True)]


def save_png(image: np.ndarray, out: Path) -> Path:
    from PIL import Image

    Image.fromarray(image).save(out)
    return out


def save_mp4(frames: list[np.ndarray], out: Path, fps: int = 30) -> Path:
    """H.264 through imageio-ffmpeg's bundled ffmpeg (frame sizes rounded up to even)."""
    import imageio.v2 as imageio

    with imageio.get_writer(out, fps=fps, codec="libx264", macro_block_size=2, quality=7) as w:
        for f in frames:
            w.append_data(f)
    return out


def trajectory_frames(traj, fps: int) -> np.ndarray:
    """Configurations at real time: one every 1/fps s of the trajectory (its end included),
    interpolated linearly between its samples."""
    t = np.append(np.arange(0.0, traj.duration, 1.0 / fps), traj.duration)
    return np.stack(
        [np.interp(t, traj.times, traj.positions[:, j]) for j in range(traj.positions.shape[1])], 1
    )


def save_gif(frames: list[np.ndarray], out: Path, fps: int = 20) -> Path:
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return out


def configuration_problems(scene: Scene, q: list[float]) -> list[str]:
    """Why ``q`` (dof,) is not a valid configuration of ``scene``: the joints outside the limits
    and the box pairs in collision (empty when it is valid)."""
    problems = []
    # Each joint's value on its own, the others at mid-range: the scene's own limit rule per joint.
    probe = ((scene.joint_low + scene.joint_high) / 2).repeat(scene.dof, 1)
    probe.diagonal().copy_(torch.as_tensor(q, dtype=scene.dtype, device=scene.device))
    outside = torch.nonzero(~scene.within_limits(probe)).flatten().tolist()
    if outside:
        joints = ", ".join(
            f"{scene.joint_names[j]} = {q[j]:.4g} not in ({float(scene.joint_low[j]):.4g}, "
            f"{float(scene.joint_high[j]):.4g})"
            for j in outside
        )
        problems.append(f"outside the joint limits: {joints}")
    pairs = scene.colliding_pairs(q)[0]
    if pairs:
        problems.append("in collision: " + ", ".join(f"{a} with {b}" for a, b in pairs))
    return problems


def in_layout(scene: Scene, layout) -> Scene:
    """The fixed scene of one layout (K x 9 numbers, flat or (K, 9)) of a scene with randomised
    obstacles; an error names what was expected."""
    space = scene.layouts
    if space is None:
        raise ValueError(f"--obstacles: scene {scene.name!r} has no randomised obstacles")
    values = np.asarray(layout, dtype=np.float64).reshape(-1)
    if values.size != 9 * space.shape[0]:
        raise ValueError(
            f"--obstacles must be {9 * space.shape[0]} numbers (9 per randomised obstacle {space.names}: "
            f"centre xyz, size xyz, rpy), got {values.size}"
        )
    return scene.with_obstacles(values.reshape(space.shape))


def load_layout(path: Path, index: int):
    """The layout query ``index`` of a ``mammrl.plan`` JSON file was planned in, or None."""
    data = read_json(path, "path file")
    if isinstance(data, dict) and isinstance(data.get("queries"), list) and 0 <= index < len(data["queries"]):
        query = data["queries"][index]
        return query.get("obstacles") if isinstance(query, dict) else None
    return None


def load_waypoints(path: Path, index: int) -> np.ndarray:
    """The path of query ``index`` in a JSON file written by ``mammrl.plan`` (or the file's
    list of waypoints) as a float64 array; its shape is checked where it is drawn."""
    data = read_json(path, "path file")
    if isinstance(data, dict) and isinstance(data.get("queries"), list):
        queries = data["queries"]
        if not 0 <= index < len(queries):
            held = f"indices 0 to {len(queries) - 1}" if queries else "none"
            raise ValueError(f"--index {index} is out of range: {path} holds {len(queries)} path(s) ({held})")
        query = queries[index]
        if not isinstance(query, dict) or "path" not in query:
            raise ValueError(f"path file {path}: query {index} has no 'path' entry")
        if query["path"] is None:
            why = f": {query['reason']}" if query.get("reason") else ""
            raise ValueError(f"path file {path}: query {index} has no path (planning failed{why})")
        data = query["path"]
    elif not isinstance(data, list):
        raise ValueError(
            f"path file {path}: expected the JSON written by mammrl.plan (an object with a "
            "'queries' list) or a list of waypoints"
        )
    try:
        return np.asarray(data, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"path file {path}: waypoints must be lists of numbers, (L, dof) ({e})") from None


@command
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mammrl.render", description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", default="dual_arm")
    p.add_argument("--q", type=vector, help="a configuration: dof numbers separated by spaces or commas")
    p.add_argument("--path", type=Path, help="a JSON file written by mammrl.plan (or a list of waypoints)")
    p.add_argument("--trajectory", type=Path, help="a JSON file written by mammrl.plan --trajectory")
    p.add_argument(
        "--moving-run",
        type=Path,
        help="a run on a moving scene: plan its held-out query --index and play it with the obstacles moving",
    )
    p.add_argument(
        "--index",
        type=int,
        nargs="+",
        default=[0],
        help="which query of --path (several: side by side) or --trajectory",
    )
    p.add_argument(
        "--obstacles", type=vector, help="a layout: K x 9 numbers (scenes with randomised obstacles)"
    )
    p.add_argument(
        "--out", type=Path, required=True, help=".png for --q, .gif for --path, .mp4 or .gif for --trajectory"
    )
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--fps", type=int, default=20)
    a = p.parse_args(argv)
    if sum(x is not None for x in (a.q, a.path, a.trajectory, a.moving_run)) != 1:
        p.error("give exactly one of --q, --path, --trajectory and --moving-run")
    if len(a.index) > 1 and a.path is None:
        p.error("several --index values need --path (their animations play side by side)")
    if a.trajectory is not None or a.moving_run is not None:
        a.index = a.index[0]
        return _play(a) if a.trajectory is not None else _play_moving(a)
    if a.path is not None and len(a.index) > 1:
        return _side_by_side(a)
    a.index = a.index[0]
    scene = load_scene(a.scene)
    layout = a.obstacles
    if layout is None and a.path is not None:
        layout = load_layout(a.path, a.index)
    if layout is not None:
        scene = in_layout(scene, layout)
    if a.q is not None:
        if len(a.q) != scene.dof or not np.all(np.isfinite(a.q)):
            raise ValueError(
                f"--q must be {scene.dof} finite numbers (one per joint of {scene.name}), got {a.q}"
            )
        for problem in configuration_problems(scene, a.q):
            print(f"warning: --q is {problem}; drawn anyway", file=sys.stderr)
    else:
        waypoints = load_waypoints(a.path, a.index)
    with SceneRenderer(scene, a.width, a.height) as renderer:
        if a.q is not None:
            save_png(renderer.render(a.q), a.out)
        else:
            save_gif(renderer.render_path(waypoints), a.out, a.fps)
    print(a.out)
    return 0


def _side_by_side(a) -> int:
    """Several queries of a path file, each drawn in its own layout, animated side by side
    (a finished path holds its last frame until the longest ends)."""
    base = load_scene(a.scene)
    panels = []
    for index in a.index:
        waypoints = load_waypoints(a.path, index)
        layout = a.obstacles if a.obstacles is not None else load_layout(a.path, index)
        scene = base if layout is None else in_layout(base, layout)
        with SceneRenderer(scene, a.width, a.height) as renderer:
            panels.append(renderer.render_path(waypoints))
    length = max(len(f) for f in panels)
    frames = [np.concatenate([f[min(i, len(f) - 1)] for f in panels], axis=1) for i in range(length)]
    save_gif(frames, a.out, a.fps)
    print(a.out)
    return 0


def _play(a) -> int:
    """--trajectory: the scene named in the file, one frame every 1/fps s of its time."""
    from mammrl.trajectory import load_trajectory

    if a.out.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"--out {str(a.out)!r}: a trajectory plays as .mp4 or .gif")
    if a.fps <= 0:
        raise ValueError(f"--fps {a.fps} must be a positive number of frames per second")
    scene, traj = load_trajectory(a.trajectory, a.index)  # the file's own scene
    with SceneRenderer(scene, a.width, a.height) as renderer:
        frames = [renderer.render(q) for q in trajectory_frames(traj, a.fps)]
    (save_mp4 if a.out.suffix.lower() == ".mp4" else save_gif)(frames, a.out, a.fps)
    print(a.out)
    return 0


def _play_moving(a) -> int:
    """--moving-run: held-out query --index of the run's evaluation set (seed 0), planned by the
    run's timed planner and played at real time with the obstacles where they are."""
    from mammrl.planners.moving import TimedPolicyPlanner
    from mammrl.problem import make_query_set

    if a.out.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"--out {str(a.out)!r}: a timed plan plays as .mp4 or .gif")
    planner = TimedPolicyPlanner.from_run(a.moving_run)
    scene, i = planner.scene, a.index
    qs = make_query_set(scene, i + 1, 0, planner.env_config.goal_tolerance)
    phase = qs.phase[i].numpy()
    layout = None if qs.obstacles is None else qs.obstacles[i].numpy()
    result = planner.plan(qs.start[i], qs.goal[i], layout, phase=phase)
    if not result.success[0]:
        raise ValueError(f"held-out query {i} of {a.moving_run} is not solved: {result.reason[0]}")
    with SceneRenderer(scene, a.width, a.height) as renderer:
        frames = timed_plan_frames(renderer, result.paths[0], result.times[0], phase, layout, a.fps)
    (save_mp4 if a.out.suffix.lower() == ".mp4" else save_gif)(frames, a.out, a.fps)
    print(f"{a.out}: {result.times[0][-1]:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
