"""Build a dm_control MJCF model of a scene: bodies, box geoms, hinges, obstacles, floor.

Every geom has ``contype = conaffinity = 0`` and the checked box pairs are listed as
explicit ``<contact><pair>`` elements, so MuJoCo's collision pipeline tests exactly the
pairs the torch checker tests (no parent/child or same-body filtering surprises).
Geom names are ``<arm>_<box>`` for arm boxes and the obstacle's name for obstacles;
body names are ``<arm>`` for the base and ``<arm>_<frame>`` for each frame.
"""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control import mjcf

from mammrl.scene.spec import BASE_FRAME, SceneSpec

__all__ = ["build_mjcf", "geom_name", "joint_name", "mat_to_quat", "qpos_addresses"]

_ARM_RGBA = [(0.9, 0.6, 0.2, 1), (0.2, 0.6, 0.9, 1), (0.4, 0.8, 0.4, 1), (0.8, 0.4, 0.8, 1)]


def mat_to_quat(rot) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(rot, dtype=np.float64).reshape(-1))
    return quat


def geom_name(arm: str, box: str) -> str:
    return f"{arm}_{box}"


_OVERVIEW_AXES = (0.757, 0.653, 0.0, -0.3, 0.348, 0.888)
_OVERVIEW_OFFSET = np.array([0.75, -0.725, 0.55])  # from the bases' centre, on the paper's scene
_REACH = 0.38  # about an OpenMANIPULATOR-X arm's reach (m)


def _reach(spec: SceneSpec, arm_type: str) -> float:
    """About how far an arm of ``arm_type`` reaches: its frames' offsets end to end, and never
    less than an OpenMANIPULATOR-X's (the paper's view)."""
    return max(_REACH, sum(float(np.linalg.norm(f.pos)) for f in spec.arm_types[arm_type].frames))


def _overview_position(spec: SceneSpec) -> tuple[float, ...]:
    """The overview camera: the paper scene's view, moved to the centre of the arm bases and
    pulled back in proportion to the radius the arms reach from it (so 3 to 6 arms, and
    larger arms, fit)."""
    bases = np.array([a.pos for a in spec.arms], dtype=float)
    centre = np.array([*bases[:, :2].mean(0), 0.0])
    reach = max(_reach(spec, a.type) for a in spec.arms)
    radius = float(np.linalg.norm(bases[:, :2] - centre[:2], axis=1).max()) + reach
    paper = 0.175 + _REACH  # the paper's two bases are 0.35 m apart
    return tuple(centre + _OVERVIEW_OFFSET * max(1.0, radius / paper))


def build_mjcf(spec: SceneSpec) -> mjcf.RootElement:
    """The scene as an ``mjcf.RootElement``; joint order in qpos equals the scene's dof order."""
    root = mjcf.RootElement(model=spec.name)
    root.compiler.angle = "radian"
    root.option.gravity = (0, 0, 0)
    root.visual.headlight.ambient = (0.4, 0.4, 0.4)
    root.asset.add(
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        width=256,
        height=256,
        rgb1=(0.85, 0.85, 0.85),
        rgb2=(0.7, 0.7, 0.7),
    )
    root.asset.add("material", name="grid", texture="grid", texrepeat=(8, 8))
    root.worldbody.add("light", pos=(0.3, 0.2, 1.5), dir=(0, 0, -1), directional=True)
    root.worldbody.add("camera", name="overview", pos=_overview_position(spec), xyaxes=_OVERVIEW_AXES)

    geoms: dict[str, object] = {}
    for o in spec.obstacles:
        geoms[o.name] = root.worldbody.add(
            "geom",
            name=o.name,
            type="box",
            pos=o.center,
            size=np.asarray(o.size) / 2,
            quat=mat_to_quat(o.rot),
            contype=0,
            conaffinity=0,
            **(
                {"material": "grid", "rgba": (1, 1, 1, 1)}
                if o.name == "floor"
                else {"rgba": (0.55, 0.35, 0.2, 1)}
            ),
        )

    arm_geoms: list[list] = []
    for ai, arm in enumerate(spec.arms):
        at = spec.arm_types[arm.type]
        rgba = _ARM_RGBA[ai % len(_ARM_RGBA)]
        bodies = {
            BASE_FRAME: root.worldbody.add("body", name=arm.name, pos=arm.pos, quat=mat_to_quat(arm.rot))
        }
        parent = bodies[BASE_FRAME]
        for f in at.frames:
            body = parent.add("body", name=f"{arm.name}_{f.name}", pos=f.pos, quat=mat_to_quat(f.rot))
            if f.joint is not None:
                body.add(
                    "joint",
                    name=joint_name(f"{arm.name}/{f.name}"),
                    type="hinge",
                    axis=f.joint.axis,
                    range=(f.joint.low, f.joint.high),
                    limited=True,
                    damping=0.1,
                )
            bodies[f.name] = parent = body
        arm_geoms.append(
            [
                bodies[b.frame].add(
                    "geom",
                    name=geom_name(arm.name, b.name),
                    type="box",
                    pos=b.center,
                    size=np.asarray(b.size) / 2,
                    contype=0,
                    conaffinity=0,
                    rgba=rgba,
                    mass=0.1,
                )
                for b in at.boxes
            ]
        )

    box_geoms = [g for gs in arm_geoms for g in gs] + [geoms[o.name] for o in spec.obstacles]
    for a, b in spec.checked_pairs():
        root.contact.add("pair", geom1=box_geoms[a], geom2=box_geoms[b])
    return root


def joint_name(scene_joint: str) -> str:
    """The MJCF name of a scene joint ``<arm>/<frame>`` (as in ``SceneSpec.joints``): ``<arm>_<frame>``."""
    return scene_joint.replace("/", "_")


def qpos_addresses(model: mujoco.MjModel, joint_names: list[str]) -> np.ndarray:
    """Indices into ``qpos`` of the scene joints ``<arm>/<frame>``, in the given order (that of q)."""
    out = []
    for name in joint_names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint_name(name))
        if jid < 0:
            raise KeyError(f"no joint named {joint_name(name)!r} (scene joint {name!r}) in the MJCF model")
        out.append(model.jnt_qposadr[jid])
    return np.array(out, dtype=np.int64)
