"""The scene as data: parse and validate ``conf/scene/<name>.yaml`` into frozen dataclasses.

A scene is m arms (each an instance of an arm *type* at a base pose), every arm type a
kinematic chain of frames (a fixed transform, then optionally one revolute joint about a
local axis) with oriented boxes attached to its frames, plus static obstacle boxes.
Units are metres and radians; rotations are 3x3 matrices (rows) or URDF ``rpy``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mammrl.paths import conf_dir

__all__ = [
    "ArmSpec",
    "ArmTypeSpec",
    "BoxSpec",
    "FrameSpec",
    "JointSpec",
    "ObstacleSpec",
    "SceneError",
    "SceneSpec",
    "available_scenes",
    "load_scene_spec",
]

BASE_FRAME = "base"


class SceneError(ValueError):
    """A scene file or scene name is invalid; the message names the file and the field."""


@dataclass(frozen=True)
class JointSpec:
    axis: tuple[float, float, float]  # unit vector in the frame's own coordinates
    low: float
    high: float


@dataclass(frozen=True)
class FrameSpec:
    """A frame: ``parent · translate(pos) · rot · R_axis(q)`` (the joint part only if any)."""

    name: str
    pos: tuple[float, float, float]
    rot: tuple[tuple[float, ...], ...]  # 3x3 rows
    joint: JointSpec | None


@dataclass(frozen=True)
class BoxSpec:
    """A box fixed in a frame (``base`` or a frame name), axis-aligned with that frame."""

    name: str
    frame: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]  # full edge lengths


@dataclass(frozen=True)
class ArmTypeSpec:
    name: str
    frames: tuple[FrameSpec, ...]
    boxes: tuple[BoxSpec, ...]
    self_pairs: tuple[tuple[int, int], ...]  # indices into boxes, i < j

    @property
    def dof(self) -> int:
        return sum(f.joint is not None for f in self.frames)


@dataclass(frozen=True)
class ArmSpec:
    name: str
    type: str
    pos: tuple[float, float, float]
    rot: tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class ObstacleSpec:
    name: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]
    rot: tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class SceneSpec:
    name: str
    arm_types: dict[str, ArmTypeSpec]
    arms: tuple[ArmSpec, ...]
    obstacles: tuple[ObstacleSpec, ...]
    sat_eps: float = 1e-6  # added to |R| in the separating-axis test, against parallel edges
    source: str = field(default="<dict>", compare=False)  # where it was read from; not geometry

    def fingerprint(self) -> str:
        """A short hash of the geometry (everything but ``source``): equal scenes, equal hashes."""
        data = {k: v for k, v in asdict(self).items() if k != "source"}
        return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]

    @property
    def dof(self) -> int:
        return sum(self.arm_types[a.type].dof for a in self.arms)

    def joints(self) -> list[tuple[str, float, float]]:
        """(name ``<arm>/<frame>``, low, high) of every joint, in the order of q."""
        return [
            (f"{arm.name}/{f.name}", f.joint.low, f.joint.high)
            for arm in self.arms
            for f in self.arm_types[arm.type].frames
            if f.joint is not None
        ]


# --------------------------------------------------------------------------- parsing helpers


class _Ctx:
    """Carries the file name so that every error says where the bad field is."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, msg: str) -> SceneError:
        return SceneError(f"scene file {self.source}: {where}: {msg}")

    def get(self, d: Any, key: str, where: str, default: Any = ...) -> Any:
        if not isinstance(d, dict):
            raise self.fail(where, f"expected a mapping, got {type(d).__name__}")
        if key not in d:
            if default is ...:
                raise self.fail(where, f"missing field {key!r}")
            return default
        return d[key]

    def nonempty_list(self, d: Any, key: str, where: str, what: str) -> list:
        value = self.get(d, key, where)
        if not isinstance(value, list) or not value:
            raise self.fail(
                f"{where}.{key}" if where != "top level" else key, f"expected a non-empty list of {what}"
            )
        return value

    def vec(self, value: Any, where: str, n: int = 3, positive: bool = False) -> tuple:
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.fail(where, f"expected {n} numbers, got {value!r}") from None
        if arr.shape != (n,):
            raise self.fail(where, f"expected {n} numbers, got {value!r}")
        if not np.all(np.isfinite(arr)):
            raise self.fail(where, f"values must be finite, got {value!r}")
        if positive and not np.all(arr > 0):
            raise self.fail(where, f"sizes must be > 0, got {value!r}")
        return tuple(float(x) for x in arr)

    def rotation(self, d: dict, where: str) -> tuple[tuple[float, ...], ...]:
        has_rot, has_rpy = "rot" in d, "rpy" in d
        if has_rot and has_rpy:
            raise self.fail(where, "give either 'rot' or 'rpy', not both")
        if has_rpy:
            r, p, y = self.vec(d["rpy"], f"{where}.rpy")
            mat = _rpy_matrix(r, p, y)
        elif has_rot:
            try:
                mat = np.asarray(d["rot"], dtype=np.float64)
            except (TypeError, ValueError):
                raise self.fail(f"{where}.rot", f"expected a 3x3 matrix, got {d['rot']!r}") from None
            if mat.shape != (3, 3):
                raise self.fail(f"{where}.rot", f"expected a 3x3 matrix, got {d['rot']!r}")
            if not np.allclose(mat @ mat.T, np.eye(3), atol=1e-9) or np.linalg.det(mat) < 0:
                raise self.fail(f"{where}.rot", "must be a proper rotation matrix (orthonormal, det +1)")
        else:
            mat = np.eye(3)
        return tuple(tuple(float(x) for x in row) for row in mat)


def _rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    """URDF convention: R = Rz(yaw) · Ry(pitch) · Rx(roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _name(ctx: _Ctx, d: Any, where: str, seen: set[str]) -> str:
    name = ctx.get(d, "name", where)
    if not isinstance(name, str) or not name.replace("_", "").isalnum():
        raise ctx.fail(where, f"name must be an identifier (letters, digits, _), got {name!r}")
    if name in seen:
        raise ctx.fail(where, f"duplicate name {name!r}")
    seen.add(name)
    return name


def _parse_arm_type(ctx: _Ctx, type_name: str, d: Any) -> ArmTypeSpec:
    where = f"arm_types.{type_name}"
    frames_raw = ctx.nonempty_list(d, "frames", where, "frames")
    names: set[str] = {BASE_FRAME}
    frames = []
    for i, f in enumerate(frames_raw):
        fw = f"{where}.frames[{i}]"
        name = _name(ctx, f, fw, names)
        pos = ctx.vec(ctx.get(f, "pos", fw), f"{fw}.pos")
        rot = ctx.rotation(f, fw)
        joint = None
        j = ctx.get(f, "joint", fw, None)
        if j is not None:
            axis = np.asarray(ctx.vec(ctx.get(j, "axis", f"{fw}.joint"), f"{fw}.joint.axis"))
            if np.linalg.norm(axis) < 1e-9:
                raise ctx.fail(f"{fw}.joint.axis", "axis must be non-zero")
            axis = axis / np.linalg.norm(axis)
            low, high = ctx.vec(ctx.get(j, "range", f"{fw}.joint"), f"{fw}.joint.range", n=2)
            if not low < high:
                raise ctx.fail(f"{fw}.joint.range", f"expected low < high, got [{low}, {high}]")
            joint = JointSpec(tuple(float(a) for a in axis), low, high)
        frames.append(FrameSpec(name, pos, rot, joint))
    if not any(f.joint for f in frames):
        raise ctx.fail(f"{where}.frames", "an arm type needs at least one joint")

    boxes_raw = ctx.nonempty_list(d, "boxes", where, "boxes")
    box_names: set[str] = set()
    boxes = []
    for i, b in enumerate(boxes_raw):
        bw = f"{where}.boxes[{i}]"
        name = _name(ctx, b, bw, box_names)
        frame = ctx.get(b, "frame", bw)
        if frame not in names:
            raise ctx.fail(f"{bw}.frame", f"unknown frame {frame!r}; expected one of {sorted(names)}")
        boxes.append(
            BoxSpec(
                name,
                frame,
                ctx.vec(ctx.get(b, "center", bw), f"{bw}.center"),
                ctx.vec(ctx.get(b, "size", bw), f"{bw}.size", positive=True),
            )
        )

    index = {b.name: i for i, b in enumerate(boxes)}
    pairs_raw = ctx.get(d, "self_collision_pairs", where)
    if not isinstance(pairs_raw, list):
        raise ctx.fail(f"{where}.self_collision_pairs", "expected a list of [box, box] pairs")
    pairs = set()
    for i, p in enumerate(pairs_raw):
        pw = f"{where}.self_collision_pairs[{i}]"
        if not isinstance(p, list | tuple) or len(p) != 2:
            raise ctx.fail(pw, f"expected a pair of box names, got {p!r}")
        for n in p:
            if n not in index:
                raise ctx.fail(pw, f"unknown box {n!r}; expected one of {list(index)}")
        a, b = sorted((index[p[0]], index[p[1]]))
        if a == b:
            raise ctx.fail(pw, f"a box cannot collide with itself: {p!r}")
        pairs.add((a, b))
    return ArmTypeSpec(type_name, tuple(frames), tuple(boxes), tuple(sorted(pairs)))


def parse_scene_spec(data: Any, source: str = "<dict>") -> SceneSpec:
    """Validate a scene mapping (as read from YAML) and build its :class:`SceneSpec`."""
    ctx = _Ctx(source)
    if not isinstance(data, dict):
        raise ctx.fail("top level", f"expected a mapping, got {type(data).__name__}")
    name = ctx.get(data, "name", "top level")
    types_raw = ctx.get(data, "arm_types", "top level")
    if not isinstance(types_raw, dict) or not types_raw:
        raise ctx.fail("arm_types", "expected a non-empty mapping of arm type name -> definition")
    arm_types = {k: _parse_arm_type(ctx, k, v) for k, v in types_raw.items()}

    arms_raw = ctx.nonempty_list(data, "arms", "top level", "arms")
    seen: set[str] = set()
    arms = []
    for i, a in enumerate(arms_raw):
        aw = f"arms[{i}]"
        arm_name = _name(ctx, a, aw, seen)
        typ = ctx.get(a, "type", aw)
        if typ not in arm_types:
            raise ctx.fail(f"{aw}.type", f"unknown arm type {typ!r}; expected one of {list(arm_types)}")
        arms.append(ArmSpec(arm_name, typ, ctx.vec(ctx.get(a, "pos", aw), f"{aw}.pos"), ctx.rotation(a, aw)))

    obstacles = []
    obstacles_raw = ctx.get(data, "obstacles", "top level", [])
    if not isinstance(obstacles_raw, list):
        raise ctx.fail("obstacles", "expected a list of boxes")
    for i, o in enumerate(obstacles_raw):
        ow = f"obstacles[{i}]"
        obstacles.append(
            ObstacleSpec(
                _name(ctx, o, ow, seen),
                ctx.vec(ctx.get(o, "center", ow), f"{ow}.center"),
                ctx.vec(ctx.get(o, "size", ow), f"{ow}.size", positive=True),
                ctx.rotation(o, ow),
            )
        )
    eps = float(ctx.get(data, "sat_eps", "top level", 1e-6))
    return SceneSpec(str(name), arm_types, tuple(arms), tuple(obstacles), eps, source)


def available_scenes() -> list[str]:
    """Names of the scenes shipped under ``conf/scene``."""
    return sorted(p.stem for p in (conf_dir() / "scene").glob("*.yaml"))


def load_scene_spec(name_or_path: str | Path) -> SceneSpec:
    """Read a scene by name (``conf/scene/<name>.yaml``) or by path to a YAML file."""
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        path = conf_dir() / "scene" / f"{name_or_path}.yaml"
        if not path.is_file():
            raise SceneError(
                f"unknown scene {str(name_or_path)!r}; expected one of {available_scenes()} "
                "or a path to a .yaml file"
            )
    elif not path.is_file():
        raise SceneError(f"scene file {str(path)!r} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise SceneError(f"scene file {path}: not valid YAML: {e}") from None
    return parse_scene_spec(data, str(path))
