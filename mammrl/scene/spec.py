"""The scene as data: parse and validate ``conf/scene/<name>.yaml`` into frozen dataclasses.

A scene is m arms (each an instance of an arm *type* at a base pose), every arm type a
kinematic chain of frames (a fixed transform, then optionally one revolute joint about a
local axis) with oriented boxes attached to its frames, plus static obstacle boxes.
Units are metres and radians; rotations are 3x3 matrices (rows) or URDF ``rpy``.

A scene file may take its arm types from ``conf/arm_type/<file>.yaml`` through a Hydra
defaults list (``- /arm_type@arm_types.<name>: <file>`` and ``- _self_``). Hydra composes it
when the scene is a config group of a run; :func:`parse_scene_spec` resolves the same subset
itself, so a scene read by name or path equals the one Hydra puts in ``cfg.scene``.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import hashlib
import json
import math
import re
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from omegaconf import DictConfig, OmegaConf

from mammrl.errors import UserError
from mammrl.paths import conf_dir
from mammrl.scene.motion import MOTION_KINDS, MotionSpec

__all__ = [
    "ArmSpec",
    "ArmTypeSpec",
    "BoxSpec",
    "FrameSpec",
    "JointSpec",
    "LAYOUT_PARAMS",
    "MotionSpec",
    "ObstacleSpec",
    "SceneError",
    "SceneSpec",
    "available_arm_types",
    "available_scenes",
    "load_scene_config",
    "load_scene_spec",
    "parse_scene_spec",
    "scene_differences",
]

BASE_FRAME = "base"


class SceneError(UserError):
    """A scene file or scene name is invalid; the message names the file and the field."""


@dataclass(frozen=True)
class JointSpec:
    """A revolute joint: its axis, position range (rad), and the velocity (rad/s) and
    acceleration (rad/s²) limits that timed trajectories keep to (``mammrl.trajectory``).
    The limits are not geometry: scenes that differ only in them compare equal."""

    axis: tuple[float, float, float]  # unit vector in the frame's own coordinates
    low: float
    high: float
    velocity: float = field(default=1.0, compare=False)  # conservative defaults for
    acceleration: float = field(default=1.0, compare=False)  # a joint that gives none
    #: the robot's own name of the joint (``shoulder_pan_joint``): ROS 2 exports use it,
    #: prefixed with the arm's name; None: ``joint<k>``
    name: str | None = field(default=None, compare=False)


#: The fields of a joint that are geometry: those its spec compares (its limits are not).
_JOINT_GEOMETRY = tuple(f.name for f in fields(JointSpec) if f.compare)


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


#: The nine numbers of a randomised obstacle in a layout, in order: centre, full size, URDF rpy.
LAYOUT_PARAMS = ("x", "y", "z", "sx", "sy", "sz", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class ObstacleSpec:
    """A world box. ``random`` makes it part of the scene's layout distribution: per parameter of
    :data:`LAYOUT_PARAMS` either ``(name, low, high, "")`` (uniform in [low, high]) or
    ``(name, low, high, other)`` (equal to the parameter ``other``, whose range it repeats);
    the parameters it does not name stay at the nominal values (``center``, ``size``, ``rpy``).
    ``motion`` makes it move (:mod:`mammrl.scene.motion`). An obstacle with neither is fixed."""

    name: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]
    rot: tuple[tuple[float, ...], ...]
    rpy: tuple[float, float, float] | None = None  # randomised obstacles: the nominal rpy
    random: tuple[tuple[str, float, float, str], ...] = ()
    motion: MotionSpec | None = None

    @property
    def nominal(self) -> tuple[float, ...]:
        """The nine layout numbers of the nominal box (:data:`LAYOUT_PARAMS` order)."""
        return (*self.center, *self.size, *(self.rpy or (0.0, 0.0, 0.0)))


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
        for arm_type in data["arm_types"].values():  # the joints' limits are not geometry
            for frame in arm_type["frames"]:
                if frame["joint"]:
                    frame["joint"] = {k: frame["joint"][k] for k in _JOINT_GEOMETRY}
        return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]

    @property
    def dof(self) -> int:
        return sum(self.arm_types[a.type].dof for a in self.arms)

    @property
    def randomised(self) -> tuple[int, ...]:
        """Indices into ``obstacles`` of the rows of a layout, in order: the obstacles drawn per
        episode (``random``) and the moving ones (``motion``)."""
        return tuple(i for i, o in enumerate(self.obstacles) if o.random or o.motion is not None)

    @property
    def moving(self) -> tuple[int, ...]:
        """Indices into ``obstacles`` of the moving ones, in order."""
        return tuple(i for i, o in enumerate(self.obstacles) if o.motion is not None)

    def box_offsets(self) -> list[int]:
        """Index of each arm's first box, then the number of arm boxes: boxes are numbered arm-major
        (each arm's boxes in its type's order), then the obstacles."""
        offsets = [0]
        for arm in self.arms:
            offsets.append(offsets[-1] + len(self.arm_types[arm.type].boxes))
        return offsets

    def checked_pairs(self) -> list[tuple[int, int]]:
        """The box pairs a collision check tests, as box indices (see :meth:`box_offsets`), i < j:
        each arm's self pairs, every box of one arm x every box of another, every arm box x
        every obstacle. Obstacles are never checked against each other."""
        first = self.box_offsets()
        num_arm_boxes = first[-1]
        arm_of = [ai for ai in range(len(self.arms)) for _ in range(first[ai], first[ai + 1])]
        pairs = [
            (first[ai] + i, first[ai] + j)
            for ai, arm in enumerate(self.arms)
            for i, j in self.arm_types[arm.type].self_pairs
        ]
        pairs += [
            (a, b)
            for a in range(num_arm_boxes)
            for b in range(a + 1, num_arm_boxes)
            if arm_of[a] != arm_of[b]
        ]
        pairs += [(a, num_arm_boxes + o) for a in range(num_arm_boxes) for o in range(len(self.obstacles))]
        return pairs

    def arm_slices(self) -> dict[str, slice]:
        """Each arm's joints in q, by arm name, in the order of the arms."""
        out, start = {}, 0
        for arm in self.arms:
            n = self.arm_types[arm.type].dof
            out[arm.name], start = slice(start, start + n), start + n
        return out

    def joint_specs(self) -> list[JointSpec]:
        """Every joint's spec, in the order of q."""
        return [f.joint for arm in self.arms for f in self.arm_types[arm.type].frames if f.joint is not None]

    def joints(self) -> list[tuple[str, float, float]]:
        """(name ``<arm>/<frame>``, low, high) of every joint, in the order of q."""
        return [
            (f"{arm.name}/{f.name}", f.joint.low, f.joint.high)
            for arm in self.arms
            for f in self.arm_types[arm.type].frames
            if f.joint is not None
        ]


# --------------------------------------------------------------------------- parsing helpers

# The keys each level of a scene file may have; anything else is an error (a typo would
# otherwise drop an obstacle, a rotation or a limit without a word).
_KEYS = {
    "scene": ("name", "arm_types", "arms", "obstacles", "sat_eps", "cell"),
    "arm type": ("frames", "boxes", "self_collision_pairs", "ranges"),
    "frame": ("name", "pos", "rot", "rpy", "joint"),
    "joint": ("name", "axis", "range", "velocity", "acceleration"),
    "box": ("name", "frame", "center", "size"),
    "arm": ("name", "type", "pos", "rot", "rpy"),
    "obstacle": ("name", "center", "size", "rot", "rpy", "random", "motion"),
    "motion": ("kind", "axis", "amplitude", "pivot", "period", "phase"),
}
_DEFAULTS = "defaults"  # the Hydra defaults list, present until the scene is composed
_SELF = "_self_"
_ARM_TYPE_ENTRY = re.compile(r"/arm_type@arm_types\.(\w+)")


class _Ctx:
    """Carries the file name so that every error says where the bad field is; ``notes``: per
    field prefix (``arm_types.omx3.frames``), which file that field was read from, the note of
    the longest prefix of the bad field being added to its error (else ``note``)."""

    def __init__(self, source: str, note: str = "", notes: dict[str, str] | None = None):
        self.source, self.note, self.notes = source, note, notes or {}

    def _note(self, where: str) -> str:
        hits = [p for p in self.notes if where == p or where.startswith((f"{p}.", f"{p}["))]
        return self.notes[max(hits, key=len)] if hits else self.note

    def fail(self, where: str, msg: str) -> SceneError:
        note = self._note(where)
        note = f" ({note})" if note else ""
        return SceneError(f"scene file {self.source}: {where}: {msg}{note}")

    def mapping(self, d: Any, where: str, level: str, extra: tuple[str, ...] = ()) -> dict:
        """``d`` as a mapping whose keys are all known at ``level`` (``_KEYS``, plus ``extra``)."""
        if not isinstance(d, dict):
            raise self.fail(where, f"expected a mapping, got {type(d).__name__}")
        known = [*_KEYS[level], *extra]
        for key in d:
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise self.fail(where, f"unknown key {key!r}{hint} (known keys: {sorted(known)})")
        return d

    def get(self, d: dict, key: str, where: str, default: Any = ...) -> Any:
        if key not in d:
            if default is ...:
                raise self.fail(where, f"missing field {key!r}")
            return default
        return d[key]

    def nonempty_list(self, d: dict, key: str, where: str, what: str) -> list:
        value = self.get(d, key, where)
        if not isinstance(value, list) or not value:
            raise self.fail(
                f"{where}.{key}" if where != "top level" else key, f"expected a non-empty list of {what}"
            )
        return value

    def number(self, value: Any, where: str, positive: bool = False) -> float:
        try:
            x = _as_float(value)
        except (TypeError, ValueError):
            raise self.fail(where, f"expected a number, got {value!r}") from None
        if not math.isfinite(x):
            raise self.fail(where, f"value must be finite, got {value!r}")
        if positive and not x > 0:
            raise self.fail(where, f"must be > 0, got {value!r}")
        return x

    def vec(self, value: Any, where: str, n: int = 3, positive: bool = False) -> tuple:
        try:
            if not isinstance(value, list | tuple) or len(value) != n:
                raise ValueError
            arr = np.array([_as_float(x) for x in value])
        except (TypeError, ValueError):
            raise self.fail(where, f"expected {n} numbers, got {value!r}") from None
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
            mat = rpy_matrix(r, p, y)
        elif has_rot:
            rows = d["rot"]
            if not isinstance(rows, list | tuple) or len(rows) != 3:
                raise self.fail(f"{where}.rot", f"expected a 3x3 matrix (3 rows of 3 numbers), got {rows!r}")
            mat = np.array([self.vec(row, f"{where}.rot[{i}]") for i, row in enumerate(rows)])
            if not np.allclose(mat @ mat.T, np.eye(3), atol=1e-9) or np.linalg.det(mat) < 0:
                raise self.fail(f"{where}.rot", "must be a proper rotation matrix (orthonormal, det +1)")
        else:
            mat = np.eye(3)
        return tuple(tuple(float(x) for x in row) for row in mat)


def _as_float(x: Any) -> float:
    """A YAML scalar as a number: ints, floats, and numeric strings (PyYAML reads ``1e-6``,
    without a dot, as a string; Hydra's loader reads it as a float). Booleans are not numbers."""
    if isinstance(x, bool) or not isinstance(x, int | float | str):
        raise TypeError(f"not a number: {x!r}")
    return float(x)


def rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    """URDF convention: R = Rz(yaw) · Ry(pitch) · Rx(roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _identifier(ctx: _Ctx, name: Any, where: str) -> str:
    if not isinstance(name, str) or not name.replace("_", "").isalnum():
        raise ctx.fail(where, f"name must be an identifier (letters, digits, _), got {name!r}")
    return name


def _name(ctx: _Ctx, d: dict, where: str, seen: set[str]) -> str:
    name = _identifier(ctx, ctx.get(d, "name", where), where)
    if name in seen:
        raise ctx.fail(where, f"duplicate name {name!r}")
    seen.add(name)
    return name


def _range(ctx: _Ctx, value: Any, where: str) -> tuple[float, float]:
    """A joint range [low, high] with low < high."""
    low, high = ctx.vec(value, where, n=2)
    if not low < high:
        raise ctx.fail(where, f"expected low < high, got [{low}, {high}]")
    return low, high


def _parse_joint(ctx: _Ctx, j: Any, where: str) -> JointSpec:
    j = ctx.mapping(j, where, "joint")
    axis = np.asarray(ctx.vec(ctx.get(j, "axis", where), f"{where}.axis"))
    if np.linalg.norm(axis) < 1e-9:
        raise ctx.fail(f"{where}.axis", "axis must be non-zero")
    axis = axis / np.linalg.norm(axis)
    low, high = _range(ctx, ctx.get(j, "range", where), f"{where}.range")
    limits = {
        key: ctx.number(j[key], f"{where}.{key}", positive=True)
        for key in ("velocity", "acceleration")
        if key in j
    }
    name = j.get("name")
    if name is not None:
        _identifier(ctx, name, f"{where}.name")
    return JointSpec(tuple(float(a) for a in axis), low, high, **limits, name=name)


def _narrowed(ctx: _Ctx, frames: list[FrameSpec], ranges: Any, where: str) -> list[FrameSpec]:
    """``frames`` with the joint ranges a cell configures (``ranges``: joint name -> [low, high]),
    as a controller's joint limits narrow the robot's: each inside the joint's own range."""
    by_name = {f.joint.name: i for i, f in enumerate(frames) if f.joint is not None and f.joint.name}
    if not isinstance(ranges, dict) or not ranges:
        raise ctx.fail(where, f"expected a mapping of joint name -> [low, high], got {ranges!r}")
    frames = list(frames)
    for name, value in ranges.items():
        if name not in by_name:
            raise ctx.fail(where, f"unknown joint {name!r}; expected one of {list(by_name)}")
        i = by_name[name]
        joint = frames[i].joint
        low, high = _range(ctx, value, f"{where}.{name}")
        if low < joint.low or high > joint.high:
            raise ctx.fail(
                f"{where}.{name}",
                f"[{low}, {high}] is not inside the joint's own range [{joint.low}, {joint.high}]: "
                "a cell's ranges can only narrow the robot's",
            )
        frames[i] = dataclasses.replace(frames[i], joint=dataclasses.replace(joint, low=low, high=high))
    return frames


def _parse_arm_type(ctx: _Ctx, type_name: str, d: Any) -> ArmTypeSpec:
    where = f"arm_types.{type_name}"
    d = ctx.mapping(d, where, "arm type")
    frames_raw = ctx.nonempty_list(d, "frames", where, "frames")
    names: set[str] = {BASE_FRAME}
    frames = []
    for i, f in enumerate(frames_raw):
        fw = f"{where}.frames[{i}]"
        f = ctx.mapping(f, fw, "frame")
        name = _name(ctx, f, fw, names)
        pos = ctx.vec(ctx.get(f, "pos", fw), f"{fw}.pos")
        rot = ctx.rotation(f, fw)
        j = ctx.get(f, "joint", fw, None)
        joint = None if j is None else _parse_joint(ctx, j, f"{fw}.joint")
        frames.append(FrameSpec(name, pos, rot, joint))
    if not any(f.joint for f in frames):
        raise ctx.fail(f"{where}.frames", "an arm type needs at least one joint")
    named = [f.joint.name for f in frames if f.joint is not None and f.joint.name is not None]
    if len(set(named)) < len(named):
        twice = sorted({n for n in named if named.count(n) > 1})
        raise ctx.fail(f"{where}.frames", f"duplicate joint names {twice}")
    if "ranges" in d:
        frames = _narrowed(ctx, frames, d["ranges"], f"{where}.ranges")

    boxes_raw = ctx.nonempty_list(d, "boxes", where, "boxes")
    box_names: set[str] = set()
    boxes = []
    for i, b in enumerate(boxes_raw):
        bw = f"{where}.boxes[{i}]"
        b = ctx.mapping(b, bw, "box")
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


def _parse_motion(ctx: _Ctx, o: dict, obstacle: ObstacleSpec, where: str) -> ObstacleSpec:
    """An obstacle's ``motion`` mapping (:class:`~mammrl.scene.motion.MotionSpec`)."""
    mw = f"{where}.motion"
    m = ctx.mapping(o["motion"], mw, "motion")
    if "rot" in o:
        raise ctx.fail(mw, "a moving obstacle gives its orientation as 'rpy' (its layout numbers), not 'rot'")
    kind = ctx.get(m, "kind", mw)
    if kind not in MOTION_KINDS:
        raise ctx.fail(f"{mw}.kind", f"unknown kind {kind!r}; expected one of {list(MOTION_KINDS)}")
    for key in ("amplitude", "pivot"):
        if key in m and key not in MOTION_KINDS[kind]:
            takes = list(MOTION_KINDS[kind])
            raise ctx.fail(f"{mw}.{key}", f"a {kind!r} motion takes no {key!r} (it takes {takes})")
    axis = np.array(ctx.vec(ctx.get(m, "axis", mw), f"{mw}.axis"))
    norm = float(np.linalg.norm(axis))
    if not norm > 1e-9:
        raise ctx.fail(f"{mw}.axis", f"expected a non-zero direction, got {m['axis']!r}")
    period = ctx.number(ctx.get(m, "period", mw), f"{mw}.period", positive=True)
    raw = ctx.get(m, "phase", mw, 0.0)
    if isinstance(raw, list | tuple):
        low, high = ctx.vec(raw, f"{mw}.phase", n=2)
        if not low <= high:
            raise ctx.fail(f"{mw}.phase", f"expected [low, high] with low <= high, got {raw!r}")
    else:
        low = high = ctx.number(raw, f"{mw}.phase")
    amplitude, pivot = 0.0, (0.0, 0.0, 0.0)
    if kind == "sine":
        amplitude = ctx.number(ctx.get(m, "amplitude", mw), f"{mw}.amplitude", positive=True)
    else:
        pivot = ctx.vec(ctx.get(m, "pivot", mw), f"{mw}.pivot")
    rpy = ctx.vec(o["rpy"], f"{where}.rpy") if "rpy" in o else (0.0, 0.0, 0.0)
    motion = MotionSpec(kind, tuple(float(x) for x in axis / norm), period, (low, high), amplitude, pivot)
    if not motion.radius(obstacle.center) > 1e-9:
        centre = list(obstacle.center)
        raise ctx.fail(f"{mw}.pivot", f"the centre {centre} lies on the orbit's axis: it would not move")
    return dataclasses.replace(obstacle, rpy=rpy, motion=motion)


def _kind(param: str) -> int:
    """0 for a centre coordinate, 1 for a size, 2 for an angle: a tie joins two of one kind."""
    return LAYOUT_PARAMS.index(param) // 3


def _parse_random(ctx: _Ctx, o: dict, obstacle: ObstacleSpec, where: str) -> ObstacleSpec:
    """An obstacle's ``random`` mapping: parameter -> [low, high] or the name of another
    parameter of the same obstacle that it equals (a square post: ``sy: sx``)."""
    where = f"{where}.random"
    raw = o["random"]
    if not isinstance(raw, dict) or not raw:
        raise ctx.fail(
            where, f"expected a mapping of parameter -> [low, high] or a parameter name, got {raw!r}"
        )
    if "rot" in o:
        raise ctx.fail(
            where, "a randomised obstacle gives its orientation as 'rpy' (its layout numbers), not 'rot'"
        )
    rpy = ctx.vec(o["rpy"], f"{where[: -len('.random')]}.rpy") if "rpy" in o else (0.0, 0.0, 0.0)
    obstacle = ObstacleSpec(obstacle.name, obstacle.center, obstacle.size, obstacle.rot, rpy)
    nominal = dict(zip(LAYOUT_PARAMS, obstacle.nominal, strict=True))
    ranges: dict[str, tuple[float, float]] = {}
    for key, value in raw.items():
        if key not in LAYOUT_PARAMS:
            close = difflib.get_close_matches(str(key), LAYOUT_PARAMS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ctx.fail(where, f"unknown parameter {key!r}{hint} (parameters: {list(LAYOUT_PARAMS)})")
        if isinstance(value, str):
            continue
        low, high = ctx.vec(value, f"{where}.{key}", n=2)
        if not low < high:
            raise ctx.fail(
                f"{where}.{key}",
                f"expected low < high, got [{low}, {high}] (a fixed value goes in center, size or rpy)",
            )
        if key.startswith("s") and low <= 0:
            raise ctx.fail(f"{where}.{key}", f"a size must stay > 0, got the range [{low}, {high}]")
        if not low <= nominal[key] <= high:
            raise ctx.fail(f"{where}.{key}", f"the nominal value {nominal[key]} lies outside [{low}, {high}]")
        ranges[key] = (low, high)
    out = []
    for key, value in raw.items():
        if isinstance(value, str):
            if value not in ranges:
                raise ctx.fail(
                    f"{where}.{key}",
                    f"{value!r} is not a parameter of this obstacle with a range; "
                    f"expected one of {sorted(ranges)}",
                )
            if _kind(key) != _kind(value):
                raise ctx.fail(
                    f"{where}.{key}", f"equals {value!r}, a parameter of another kind (centre, size, angle)"
                )
            if nominal[key] != nominal[value]:
                raise ctx.fail(
                    f"{where}.{key}",
                    f"equals {value!r}, but their nominal values differ "
                    f"({nominal[key]} and {nominal[value]})",
                )
            out.append((key, *ranges[value], value))
        else:
            out.append((key, *ranges[key], ""))
    order = {k: i for i, k in enumerate(LAYOUT_PARAMS)}
    return ObstacleSpec(
        obstacle.name,
        obstacle.center,
        obstacle.size,
        obstacle.rot,
        rpy,
        tuple(sorted(out, key=lambda r: order[r[0]])),
    )


# --------------------------------------------------------------------------- arm-type files


def available_arm_types() -> list[str]:
    """Names of the arm-type files under ``conf/arm_type``, which scene files refer to."""
    return sorted(p.stem for p in (conf_dir() / "arm_type").glob("*.yaml"))


def _merge(base: dict, update: dict) -> dict:
    """OmegaConf's merge on plain data, as Hydra composes: mappings merge key by key, anything
    else (lists included) is replaced."""
    out = dict(base)
    for key, value in update.items():
        both = isinstance(out.get(key), dict) and isinstance(value, dict)
        out[key] = _merge(out[key], value) if both else value
    return out


@functools.lru_cache(maxsize=32)
def _arm_type_file(path: Path, mtime_ns: int) -> Any:
    """An arm type file's YAML, read once per version of the file (a family's sampler parses
    a scene per draw; reading the file dominated that)."""
    return yaml.safe_load(path.read_text())


def _compose(ctx: _Ctx, data: dict) -> tuple[dict, dict[str, Path], dict[str, dict[str, Path | None]]]:
    """Resolve the scene's defaults list as Hydra does, for the subset scene files use:
    ``/arm_type@arm_types.<name>: <file>`` puts ``conf/arm_type/<file>.yaml`` at
    ``arm_types.<name>``, ``_self_`` the file's own content (implicitly last, as in Hydra);
    later entries merge over earlier ones. Returns the composed mapping, per arm type read
    from a file that file, and per arm type and key (``frames``, ...) where the composed
    value came from: its arm-type file, or None for the scene file itself (an override)."""
    entries = data[_DEFAULTS]
    if not isinstance(entries, list):
        raise ctx.fail(_DEFAULTS, f"expected a list, got {entries!r}")
    own = {k: v for k, v in data.items() if k != _DEFAULTS}
    if _SELF not in entries:
        entries = [*entries, _SELF]
    composed: dict = {}
    origins: dict[str, Path] = {}
    set_by: dict[str, dict[str, Path | None]] = {}
    for i, entry in enumerate(entries):
        where = f"{_DEFAULTS}[{i}]"
        if entry == _SELF:
            if entries.index(_SELF) != i:
                raise ctx.fail(where, f"{_SELF!r} is listed twice")
            composed = _merge(composed, own)
            types = own.get("arm_types")
            for name, content in types.items() if isinstance(types, dict) else ():
                for key in content if isinstance(content, dict) else ():
                    set_by.setdefault(name, {})[key] = None
            continue
        key, file = next(iter(entry.items())) if isinstance(entry, dict) and len(entry) == 1 else (None, None)
        match = _ARM_TYPE_ENTRY.fullmatch(key) if isinstance(key, str) else None
        if match is None or not isinstance(file, str):
            raise ctx.fail(
                where,
                f"unsupported defaults entry {entry!r}; expected '/arm_type@arm_types.<name>: <file>' "
                f"(<file> one of {available_arm_types()} under conf/arm_type) or {_SELF!r}",
            )
        name = match.group(1)
        if name in origins:
            raise ctx.fail(where, f"arm type {name!r} is listed twice")
        if file not in available_arm_types():
            raise ctx.fail(
                where,
                f"unknown arm type file {file!r}; expected one of {available_arm_types()} (conf/arm_type)",
            )
        path = conf_dir() / "arm_type" / f"{file}.yaml"
        try:
            content = copy.deepcopy(_arm_type_file(path, path.stat().st_mtime_ns))
        except yaml.YAMLError as e:
            raise SceneError(f"arm type file {path}: not valid YAML: {e}") from None
        composed = _merge(composed, {"arm_types": {name: content}})
        origins[name] = path
        for key in content if isinstance(content, dict) else ():
            set_by.setdefault(name, {})[key] = path
    return composed, origins, set_by


# --------------------------------------------------------------------------- entry points


def _arm_type_ctx(
    source: str, name: str, origins: dict[str, Path], set_by: dict[str, dict[str, Path | None]]
) -> _Ctx:
    """The error context of arm type ``name``: an error in a field its arm-type file gave is
    blamed on that file, one in a field the scene file set over it on the scene file."""
    if name not in origins:
        return _Ctx(source)
    file = origins[name]
    notes = {
        f"arm_types.{name}.{key}": (
            f"arm_types.{name} is read from {path}"
            if path is not None
            else f"arm_types.{name}.{key} is set in this scene file, over {file}"
        )
        for key, path in set_by.get(name, {}).items()
    }
    return _Ctx(source, f"arm_types.{name} is read from {file}", notes)


def parse_scene_spec(data: Any, source: str = "<dict>") -> SceneSpec:
    """Validate a scene mapping and build its :class:`SceneSpec`: as read from a scene file (its
    ``defaults`` list is resolved here) or as Hydra composed it (``cfg.scene``, plain or DictConfig)."""
    ctx = _Ctx(source)
    if isinstance(data, DictConfig):
        data = OmegaConf.to_container(data, resolve=True)
    data = ctx.mapping(data, "top level", "scene", extra=(_DEFAULTS,))
    origins: dict[str, Path] = {}
    set_by: dict[str, dict[str, Path | None]] = {}
    if _DEFAULTS in data:
        data, origins, set_by = _compose(ctx, data)
    name = ctx.get(data, "name", "top level")
    types_raw = ctx.get(data, "arm_types", "top level")
    if not isinstance(types_raw, dict) or not types_raw:
        raise ctx.fail("arm_types", "expected a non-empty mapping of arm type name -> definition")
    arm_types = {
        k: _parse_arm_type(_arm_type_ctx(source, k, origins, set_by), k, v) for k, v in types_raw.items()
    }

    arms_raw = ctx.nonempty_list(data, "arms", "top level", "arms")
    seen: set[str] = set()
    arms = []
    for i, a in enumerate(arms_raw):
        aw = f"arms[{i}]"
        a = ctx.mapping(a, aw, "arm")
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
        o = ctx.mapping(o, ow, "obstacle")
        obstacle = ObstacleSpec(
            _name(ctx, o, ow, seen),
            ctx.vec(ctx.get(o, "center", ow), f"{ow}.center"),
            ctx.vec(ctx.get(o, "size", ow), f"{ow}.size", positive=True),
            ctx.rotation(o, ow),
        )
        if "random" in o and "motion" in o:
            raise ctx.fail(
                ow, "an obstacle either moves ('motion') or is drawn per episode ('random'), not both"
            )
        if "random" in o:
            obstacle = _parse_random(ctx, o, obstacle, ow)
        if "motion" in o:
            obstacle = _parse_motion(ctx, o, obstacle, ow)
        obstacles.append(obstacle)
    eps = ctx.number(ctx.get(data, "sat_eps", "top level", 1e-6), "sat_eps", positive=True)
    if "cell" in data:  # a family of cells (mammrl.scene.workcells); this file's cell is one of them
        from mammrl.scene.workcells import WorkcellFamily

        try:
            WorkcellFamily.parse(data["cell"], arm_types, str(name))
        except ValueError as e:
            raise ctx.fail("cell", str(e).removeprefix("cell: ").removeprefix("cell.")) from None
    return SceneSpec(str(name), arm_types, tuple(arms), tuple(obstacles), eps, source)


def available_scenes() -> list[str]:
    """Names of the scenes shipped under ``conf/scene``."""
    return sorted(p.stem for p in (conf_dir() / "scene").glob("*.yaml"))


def _read_scene_file(name_or_path: str | Path) -> tuple[Any, Path]:
    """A scene file's YAML content, by name (``conf/scene/<name>.yaml``) or by path, and its path."""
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
        return yaml.safe_load(path.read_text()), path
    except yaml.YAMLError as e:
        raise SceneError(f"scene file {path}: not valid YAML: {e}") from None


def load_scene_spec(name_or_path: str | Path) -> SceneSpec:
    """Read a scene by name (``conf/scene/<name>.yaml``) or by path to a YAML file."""
    data, path = _read_scene_file(name_or_path)
    return parse_scene_spec(data, str(path))


def load_scene_config(name_or_path: str | Path) -> dict[str, Any]:
    """A scene file's mapping with its defaults list resolved: what Hydra composes into a run
    config's ``scene`` section (``scene=<name>``), checked as a scene."""
    data, path = _read_scene_file(name_or_path)
    parse_scene_spec(data, str(path))
    return _compose(_Ctx(str(path)), data)[0] if _DEFAULTS in data else data


def _differences(a: Any, b: Any, where: str, out: list[str], labels: tuple[str, str]) -> None:
    """Append to ``out`` each place where ``a`` and ``b`` (parts of two scene specs) differ,
    as ``<where>: <a> vs <b>``; fields that are not geometry (``compare=False``) are skipped."""
    if dataclasses.is_dataclass(a) and type(a) is type(b):
        for f in dataclasses.fields(a):
            if f.compare:
                where_f = f"{where}.{f.name}".lstrip(".")
                _differences(getattr(a, f.name), getattr(b, f.name), where_f, out, labels)
    elif isinstance(a, dict) and isinstance(b, dict):
        for key in [*a, *(k for k in b if k not in a)]:
            if key not in b or key not in a:
                out.append(f"{where}[{key!r}]: only in {labels[0] if key in a else labels[1]}")
            else:
                _differences(a[key], b[key], f"{where}[{key!r}]", out, labels)
    elif isinstance(a, tuple) and isinstance(b, tuple) and any(map(dataclasses.is_dataclass, (*a, *b))):
        if len(a) != len(b):
            names = [[getattr(x, "name", i) for i, x in enumerate(t)] for t in (a, b)]
            out.append(f"{where}: {len(a)} {names[0]} vs {len(b)} {names[1]}")
            return
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same = hasattr(x, "name") and getattr(x, "name", None) == getattr(y, "name", None)
            _differences(x, y, f"{where}[{i}]" + (f" ({x.name})" if same else ""), out, labels)
    elif a != b:
        out.append(f"{where}: {_short(a)} vs {_short(b)}")


def _short(x: Any) -> str:
    """A spec value in a message: tuples as lists, floats as Python prints them."""
    if isinstance(x, tuple):
        return "[" + ", ".join(_short(v) for v in x) + "]"
    return repr(x)


def scene_differences(
    a: SceneSpec, b: SceneSpec, labels: tuple[str, str] = ("the first", "the second")
) -> list[str]:
    """Where two scenes' geometry differs: one ``<field>: <a's> vs <b's>`` per differing value
    (``obstacles[0] (bar).center: [0.25, 0.18, 0.5] vs [0.25, 0.18, 0.51]``, or ``arm_types['omx4']:
    only in the second``, ``labels`` naming the two); empty when the specs are equal. The
    joints' velocity and acceleration limits are not geometry."""
    out: list[str] = []
    _differences(a, b, "", out, labels)
    return out
