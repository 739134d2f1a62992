"""Workcells: a family of cells of one arm type, drawn per cell, and the rule that says whether a
scene is one of them.

A scene file with a ``cell:`` section (``conf/scene/workcells.yaml``) declares the family; its
``arms`` and ``obstacles`` are one member, the nominal cell. A cell has 2 to 6 arms of the
family's arm type, standing on the floor:

- in a **row**: bases on a line at equal ``spacing``, all facing the same way, across the line;
  the shared workspace's centre is ``reach`` in front of the row's middle;
- on a **ring**: bases evenly spaced on a circle of ``radius``, each facing its centre (the
  workspace's centre);

each base then moved by up to ``jitter.xy`` (a disc) and turned by up to ``jitter.yaw``, the
whole cell anywhere and turned any way. Among the arms stand 0 to 4 boxes, each a **post**
(vertical, standing on the floor, a square section) or a **beam** (horizontal, at height
``z``), of any yaw, its centre within ``offset`` of the workspace's centre (horizontally) and
``clearance`` away from every base box; and a **floor**: a slab whose top is within 1 cm
below z = 0 under every base, at least ``FLOOR_MARGIN`` beyond each. Obstacles are fixed within a cell.

:meth:`WorkcellFamily.problems` is the one membership rule: it fits both arrangements to the
bases by least squares (a ring's centre, radius and phase; a row's axis, spacing and facing)
and lists what lies outside the ranges; :meth:`WorkcellFamily.sample` draws cells and keeps
those the rule accepts, so a drawn cell is a member by construction. Metres and radians.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import torch

from mammrl.errors import UserError
from mammrl.scene.spec import ArmTypeSpec, ObstacleSpec, SceneSpec, load_scene_config, parse_scene_spec

__all__ = [
    "ARRANGEMENTS",
    "FLOOR_MARGIN",
    "BeamKind",
    "Fit",
    "PostKind",
    "WorkcellError",
    "WorkcellFamily",
    "is_floor",
    "load_family",
    "sample_workcells",
]

ARRANGEMENTS = ("row", "ring")
#: metres the floor reaches beyond every base (the arms' reach is 0.38 m)
FLOOR_MARGIN = 0.4
#: how far a value of a scene may lie past a range and still be inside it (float round trips)
_TOL = 1e-6
_FLOOR_THICKNESS = 0.01  # a floor is a slab at most this thick


class WorkcellError(UserError):
    """A scene is not a cell of the family: the message lists each value out of range."""


@dataclasses.dataclass(frozen=True)
class PostKind:
    """A vertical box standing on the floor: square ``section``, ``height``, centre within
    ``offset`` of the workspace's centre."""

    offset: float
    section: tuple[float, float]
    height: tuple[float, float]


@dataclasses.dataclass(frozen=True)
class BeamKind:
    """A horizontal box: ``length`` along its long side, ``section`` across it (both sides),
    centre at height ``z`` and within ``offset`` of the workspace's centre."""

    offset: float
    section: tuple[float, float]
    length: tuple[float, float]
    z: tuple[float, float]


@dataclasses.dataclass(frozen=True)
class Fit:
    """One arrangement fitted to a cell's bases: the workspace's centre (x, y), the fitted size
    (spacing or radius), each base's distance from its place and its yaw's from its facing."""

    arrangement: str
    centre: tuple[float, float]
    size: float
    offsets: tuple[float, ...]
    turns: tuple[float, ...]


def _range(value: Any, where: str, positive: bool = True) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ValueError(f"{where}: expected [low, high], got {value!r}")
    low, high = (float(v) for v in value)
    if not (math.isfinite(low) and math.isfinite(high)) or low > high or (positive and low <= 0):
        raise ValueError(f"{where}: expected finite {'0 < ' if positive else ''}low <= high, got {value!r}")
    return low, high


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: expected a number, got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{where}: expected a finite number >= 0, got {value!r}")
    return float(value)


def _keys(d: Any, where: str, known: tuple[str, ...]) -> dict:
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected a mapping, got {d!r}")
    for bad, keys in (
        ("unknown", [k for k in d if k not in known]),
        ("missing", [k for k in known if k not in d]),
    ):
        if keys:
            raise ValueError(f"{where}: {bad} key(s) {keys} (expected {list(known)})")
    return d


def is_floor(o: ObstacleSpec) -> bool:
    """A slab at most 1 cm thick, level, its top within 1 cm below z = 0: the floor every cell
    stands on (a cell's must also reach ``FLOOR_MARGIN`` beyond every base)."""
    top = o.center[2] + o.size[2] / 2
    return -_FLOOR_THICKNESS <= top <= _TOL and o.size[2] <= _FLOOR_THICKNESS and _yaw_only(o.rot) == 0.0


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _unit(angle: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(angle), np.sin(angle)], -1)


def _yaw_only(rot: tuple[tuple[float, ...], ...]) -> float | None:
    """The yaw of a rotation about z alone, None for any other rotation."""
    r = np.asarray(rot)
    if not (np.allclose(r[2], (0, 0, 1), atol=_TOL) and np.allclose(r[:, 2], (0, 0, 1), atol=_TOL)):
        return None
    return float(math.atan2(r[1, 0], r[0, 0]))


@dataclasses.dataclass(frozen=True)
class WorkcellFamily:
    """The cells a scene file's ``cell:`` section declares (the module docstring's rules)."""

    name: str
    arm_type: str
    arm_spec: ArmTypeSpec
    arms: tuple[int, int]
    spacing: tuple[float, float]  # a row's
    reach: float  # a row's workspace centre, in front of its middle
    radius: tuple[float, float]  # a ring's
    jitter_xy: float
    jitter_yaw: float
    boxes: tuple[int, int]
    post: PostKind
    beam: BeamKind
    clearance: float

    # ------------------------------------------------------------------ parsing

    @classmethod
    def parse(cls, cell: Any, arm_types: dict[str, ArmTypeSpec], name: str) -> WorkcellFamily:
        """The family of a ``cell:`` mapping; a ``ValueError`` names the bad field."""
        keys = ("arm_type", "arms", "row", "ring", "jitter", "boxes", "post", "beam", "clearance")
        c = _keys(cell, "cell", keys)
        if c["arm_type"] not in arm_types:
            raise ValueError(
                f"cell.arm_type: unknown arm type {c['arm_type']!r}; expected one of {list(arm_types)}"
            )
        arms = _range(c["arms"], "cell.arms")
        boxes = _range(c["boxes"], "cell.boxes", positive=False)
        if arms[0] < 2 or not all(x.is_integer() for x in arms):
            raise ValueError(f"cell.arms: expected whole numbers 2 <= low <= high, got {c['arms']!r}")
        if boxes[0] < 0 or not all(x.is_integer() for x in boxes):
            raise ValueError(f"cell.boxes: expected whole numbers 0 <= low <= high, got {c['boxes']!r}")
        row = _keys(c["row"], "cell.row", ("spacing", "reach"))
        ring = _keys(c["ring"], "cell.ring", ("radius",))
        jitter = _keys(c["jitter"], "cell.jitter", ("xy", "yaw"))
        post = _keys(c["post"], "cell.post", ("offset", "section", "height"))
        beam = _keys(c["beam"], "cell.beam", ("offset", "section", "length", "z"))
        return cls(
            name=name,
            arm_type=c["arm_type"],
            arm_spec=arm_types[c["arm_type"]],
            arms=(int(arms[0]), int(arms[1])),
            spacing=_range(row["spacing"], "cell.row.spacing"),
            reach=_number(row["reach"], "cell.row.reach"),
            radius=_range(ring["radius"], "cell.ring.radius"),
            jitter_xy=_number(jitter["xy"], "cell.jitter.xy"),
            jitter_yaw=_number(jitter["yaw"], "cell.jitter.yaw"),
            boxes=(int(boxes[0]), int(boxes[1])),
            post=PostKind(
                _number(post["offset"], "cell.post.offset"),
                _range(post["section"], "cell.post.section"),
                _range(post["height"], "cell.post.height"),
            ),
            beam=BeamKind(
                _number(beam["offset"], "cell.beam.offset"),
                _range(beam["section"], "cell.beam.section"),
                _range(beam["length"], "cell.beam.length"),
                _range(beam["z"], "cell.beam.z"),
            ),
            clearance=_number(c["clearance"], "cell.clearance"),
        )

    # ------------------------------------------------------------------ membership

    def fits(self, spec: SceneSpec) -> list[Fit]:
        """Both arrangements fitted to the bases of ``spec`` (a ring needs 2+ arms, a row too)."""
        xy = np.array([a.pos[:2] for a in spec.arms], dtype=np.float64)
        yaw = np.array([_yaw_only(a.rot) or 0.0 for a in spec.arms])
        m, c = len(xy), xy.mean(0)
        d = xy - c
        out = []
        # ring: places c + r u(theta0 + 2 pi k / m), k the base's rank by angle about c
        ang = np.arctan2(d[:, 1], d[:, 0])
        k = np.argsort(np.argsort(ang))
        phi = ang - 2 * np.pi * k / m
        norm = np.linalg.norm(d, axis=1)
        theta0 = math.atan2(float((norm * np.sin(phi)).sum()), float((norm * np.cos(phi)).sum()))
        u = _unit(theta0 + 2 * np.pi * k / m)
        r = float((d * u).sum(1).mean())
        places = c + r * u
        facing = np.arctan2(-u[:, 1], -u[:, 0])
        out.append(
            Fit(
                "ring",
                tuple(c),
                r,
                tuple(np.linalg.norm(xy - places, axis=1)),
                tuple(np.abs(_wrap(yaw - facing))),
            )
        )
        # row: places c + (k - (m - 1) / 2) s a along the principal axis a, facing its normal
        a = np.linalg.svd(d, full_matrices=False)[2][0] if m > 1 else np.array([1.0, 0.0])
        k = np.argsort(np.argsort(d @ a))
        tau = k - (m - 1) / 2
        s = float((tau * (d @ a)).sum() / max((tau**2).sum(), 1e-12))
        places = c + (tau * s)[:, None] * a
        n = np.array([-a[1], a[0]])
        if (_unit(yaw) @ n).sum() < 0:
            n = -n
        facing = math.atan2(n[1], n[0])
        centre = c + self.reach * n
        out.append(
            Fit(
                "row",
                tuple(centre),
                abs(s),
                tuple(np.linalg.norm(xy - places, axis=1)),
                tuple(np.abs(_wrap(yaw - facing))),
            )
        )
        return out

    def best_fit(self, spec: SceneSpec) -> tuple[Fit, list[list[str]]] | None:
        """The arrangement that fits ``spec``'s bases with the fewest problems, and each
        arrangement's problems (:meth:`fits`' order); None for fewer than 2 arms."""
        if len(spec.arms) < 2:
            return None
        fits = self.fits(spec)
        found = [self._arrangement_problems(f) for f in fits]
        return fits[int(np.argmin([len(p) for p in found]))], found

    def _arrangement_problems(self, fit: Fit) -> list[str]:
        low, high = self.radius if fit.arrangement == "ring" else self.spacing
        what = "radius" if fit.arrangement == "ring" else "spacing"
        out = []
        if not low - _TOL <= fit.size <= high + _TOL:
            out.append(f"{fit.arrangement}: {what} {fit.size:.4f} m outside [{low}, {high}]")
        worst = int(np.argmax(fit.offsets))
        if fit.offsets[worst] > self.jitter_xy + _TOL:
            out.append(
                f"{fit.arrangement}: base {worst} is {fit.offsets[worst]:.4f} m from its place "
                f"(jitter.xy {self.jitter_xy})"
            )
        worst = int(np.argmax(fit.turns))
        if fit.turns[worst] > self.jitter_yaw + _TOL:
            out.append(
                f"{fit.arrangement}: base {worst} is turned {fit.turns[worst]:.4f} rad from its facing "
                f"(jitter.yaw {self.jitter_yaw})"
            )
        return out

    def _box_problems(self, o, centre: np.ndarray) -> tuple[list[str], list[str]]:
        """Why ``o`` is not a post, why it is not a beam (either list empty: it is one)."""
        yaw = _yaw_only(o.rot)
        sx, sy, sz = o.size
        off = float(np.linalg.norm(np.asarray(o.center[:2]) - centre))
        post, beam = [], []
        if yaw is None:
            post.append("turned about more than z")
            beam.append("turned about more than z")

        def within(value, rng, what, out):
            if not rng[0] - _TOL <= value <= rng[1] + _TOL:
                out.append(f"{what} {value:.4f} outside [{rng[0]}, {rng[1]}]")

        if abs(sx - sy) > _TOL:
            post.append(f"section {sx:.4f} x {sy:.4f} not square")
        within(sx, self.post.section, "section", post)
        within(sz, self.post.height, "height", post)
        if abs(o.center[2] - sz / 2) > _TOL:
            post.append(f"centre z {o.center[2]:.4f} not half its height (standing on the floor)")
        if off > self.post.offset + _TOL:
            post.append(f"{off:.4f} m from the workspace's centre (offset {self.post.offset})")
        within(max(sx, sy), self.beam.length, "length", beam)
        within(min(sx, sy), self.beam.section, "section", beam)
        within(sz, self.beam.section, "height of section", beam)
        within(o.center[2], self.beam.z, "centre z", beam)
        if off > self.beam.offset + _TOL:
            beam.append(f"{off:.4f} m from the workspace's centre (offset {self.beam.offset})")
        return post, beam

    def problems(self, spec: SceneSpec) -> list[str]:
        """Everything about ``spec`` outside the family, one line each; empty: it is a cell."""
        out = []
        for i, arm in enumerate(spec.arms):
            if spec.arm_types[arm.type] != self.arm_spec:
                same = "" if arm.type != self.arm_type else " (its frames, boxes or joint ranges differ)"
                out.append(
                    f"arms[{i}] {arm.name!r}: arm type {arm.type!r}{same}; "
                    f"the family's arms are {self.arm_type!r}"
                )
            if abs(arm.pos[2]) > _TOL or _yaw_only(arm.rot) is None:
                out.append(
                    f"arms[{i}] {arm.name!r}: not standing on the floor (z {arm.pos[2]}, turned about z only)"
                )
        m = len(spec.arms)
        if not self.arms[0] <= m <= self.arms[1]:
            out.append(f"{m} arms, the family has {self.arms[0]} to {self.arms[1]}")
        best = self.best_fit(spec)
        centre = np.zeros(2) if best is None else np.asarray(best[0].centre)
        if best is not None and all(best[1]):
            out.append("bases neither a ring nor a row: " + "; ".join(p for ps in best[1] for p in ps))
        floors, boxes = [], []
        xy = np.array([a.pos[:2] for a in spec.arms])
        for i, o in enumerate(spec.obstacles):
            if o.random or o.motion is not None:
                out.append(f"obstacles[{i}] {o.name!r}: drawn or moving; a cell's obstacles are fixed")
                continue
            lo = np.asarray(o.center[:2]) - np.asarray(o.size[:2]) / 2
            hi = np.asarray(o.center[:2]) + np.asarray(o.size[:2]) / 2
            under = np.all((xy - FLOOR_MARGIN >= lo - _TOL) & (xy + FLOOR_MARGIN <= hi + _TOL))
            if is_floor(o) and under:
                floors.append(i)
                continue
            post, beam = self._box_problems(o, centre)
            if post and beam:
                out.append(
                    f"obstacles[{i}] {o.name!r}: not a post ({', '.join(post)}) "
                    f"nor a beam ({', '.join(beam)})"
                )
            boxes.append(i)
        if len(floors) != 1:
            out.append(
                f"{len(floors)} floors: a cell has one slab with its top at z = 0 reaching "
                f"{FLOOR_MARGIN} m beyond every base"
            )
        if not self.boxes[0] <= len(boxes) <= self.boxes[1]:
            out.append(
                f"{len(boxes)} boxes besides the floor, the family has {self.boxes[0]} to {self.boxes[1]}"
            )
        out += [
            f"obstacles[{i}] {spec.obstacles[i].name!r}: within {self.clearance} m of a base"
            for i in self._near_bases(spec, boxes)
        ]
        return out

    def _near_bases(self, spec: SceneSpec, boxes: list[int]) -> list[int]:
        """The boxes among ``boxes`` that come within ``clearance`` of a base box."""
        from mammrl.scene.collision import obb_intersect

        base = [b for b in self.arm_spec.boxes if b.frame == "base"]
        if not boxes or not base:
            return []
        ca, ra, ha = [], [], []
        for arm in spec.arms:
            rot = np.asarray(arm.rot)
            for b in base:
                ca.append(rot @ np.asarray(b.center) + np.asarray(arm.pos))
                ra.append(rot)
                ha.append(np.asarray(b.size) / 2 + self.clearance)
        near = []
        for i in boxes:
            o = spec.obstacles[i]
            n = len(ca)
            hit = obb_intersect(
                torch.tensor(np.array(ca).T),
                torch.tensor(np.array(ra).transpose(1, 2, 0)),
                torch.tensor(np.array(ha).T),
                torch.tensor(np.asarray(o.center, dtype=np.float64)[:, None].repeat(n, 1)),
                torch.tensor(np.asarray(o.rot, dtype=np.float64)[:, :, None].repeat(n, 2)),
                torch.tensor((np.asarray(o.size, dtype=np.float64) / 2)[:, None].repeat(n, 1)),
                spec.sat_eps,
            )
            if bool(hit.any()):
                near.append(i)
        return near

    def check(self, spec: SceneSpec, allow_outside: bool = False) -> list[str]:
        """``spec``'s problems: a :class:`WorkcellError` listing them, or (``allow_outside``) the
        list, for the caller to flag."""
        found = self.problems(spec)
        if found and not allow_outside:
            raise WorkcellError(
                f"scene {spec.name!r} is not a cell of the family {self.name!r}:\n  "
                + "\n  ".join(found)
                + "\n(check(spec, allow_outside=True) returns these lines instead, "
                "for a caller that flags them)"
            )
        return found

    # ------------------------------------------------------------------ sampling

    def _draw(self, rng: np.random.Generator, name: str) -> dict:
        """One cell drawn uniformly from the ranges, its workspace centred on the origin."""
        m = int(rng.integers(self.arms[0], self.arms[1] + 1))
        arrangement = ARRANGEMENTS[int(rng.integers(2))]
        turn = rng.uniform(-np.pi, np.pi)  # the whole cell's heading
        if arrangement == "ring":
            r = rng.uniform(*self.radius)
            ang = turn + 2 * np.pi * np.arange(m) / m
            places, facing = r * _unit(ang), ang + np.pi
        else:  # the row stands reach behind the origin, facing it
            s = rng.uniform(*self.spacing)
            along, n = _unit(np.array(turn + np.pi / 2)), _unit(np.array(turn))
            places = (np.arange(m) - (m - 1) / 2)[:, None] * s * along - self.reach * n
            facing = np.full(m, turn)
        radius = self.jitter_xy * np.sqrt(rng.uniform(size=m))
        places = places + radius[:, None] * _unit(rng.uniform(-np.pi, np.pi, size=m))
        yaws = _wrap(facing + rng.uniform(-self.jitter_yaw, self.jitter_yaw, size=m))
        arms = [
            {
                "name": f"arm{i + 1}",
                "type": self.arm_type,
                "pos": [float(x), float(y), 0.0],
                "rpy": [0.0, 0.0, float(a)],
            }
            for i, ((x, y), a) in enumerate(zip(places, yaws, strict=True))
        ]
        obstacles = []
        for j in range(int(rng.integers(self.boxes[0], self.boxes[1] + 1))):
            kind = ("post", "beam")[int(rng.integers(2))]
            offset = self.post.offset if kind == "post" else self.beam.offset
            at = offset * np.sqrt(rng.uniform()) * _unit(np.array(rng.uniform(-np.pi, np.pi)))
            yaw = float(rng.uniform(-np.pi, np.pi))
            if kind == "post":
                side, height = rng.uniform(*self.post.section), rng.uniform(*self.post.height)
                box = {"center": [at[0], at[1], height / 2], "size": [side, side, height]}
            else:
                z = rng.uniform(*self.beam.z)
                box = {
                    "center": [at[0], at[1], z],
                    "size": [
                        rng.uniform(*self.beam.section),
                        rng.uniform(*self.beam.length),
                        rng.uniform(*self.beam.section),
                    ],
                }
            box = {k: [float(x) for x in v] for k, v in box.items()}
            obstacles.append({"name": f"{kind}{j + 1}", **box, "rpy": [0.0, 0.0, yaw]})
        extent = np.abs(places).max(0) + FLOOR_MARGIN + 0.1
        obstacles.append(
            {
                "name": "floor",
                "center": [0.0, 0.0, -0.002],
                "size": [float(2 * extent.max()), float(2 * extent.max()), 0.002],
            }
        )
        return {
            "defaults": [{f"/arm_type@arm_types.{self.arm_type}": self.arm_type}, "_self_"],
            "name": name,
            "arms": arms,
            "obstacles": obstacles,
        }

    def sample(self, n: int, seed: int = 0, prefix: str = "cell") -> list[dict]:
        """``n`` cells of the family as scene-file mappings (``yaml.safe_dump`` writes them out;
        :func:`~mammrl.scene.spec.parse_scene_spec` reads them), the same for the same seed."""
        return [cell for cell, _ in self._sample(n, seed, prefix)]

    def sample_specs(self, n: int, seed: int = 0, prefix: str = "cell") -> list[SceneSpec]:
        """The cells :meth:`sample` draws, parsed."""
        return [spec for _, spec in self._sample(n, seed, prefix)]

    def _sample(self, n: int, seed: int, prefix: str) -> list[tuple[dict, SceneSpec]]:
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"n: expected a whole number >= 0 of cells, got {n!r}")
        rng = np.random.default_rng(seed)
        out, tries = [], 0
        while len(out) < n:
            tries += 1
            if tries > 100 * (n + 1):
                raise RuntimeError(
                    f"family {self.name!r}: {tries} draws gave only {len(out)} cells; "
                    "its ranges leave little room"
                )
            cell = self._draw(rng, f"{prefix}_{seed}_{len(out)}")
            spec = parse_scene_spec(cell, cell["name"])
            if not self.problems(spec):
                out.append((cell, spec))
        return out


def load_family(name_or_path: str = "workcells") -> WorkcellFamily:
    """The family declared by a scene file's ``cell:`` section (by name or path)."""
    data = load_scene_config(name_or_path)
    if "cell" not in data:
        raise WorkcellError(f"scene {name_or_path!r} declares no family (no 'cell:' section)")
    spec = parse_scene_spec(data, str(name_or_path))
    return WorkcellFamily.parse(data["cell"], spec.arm_types, spec.name)


def sample_workcells(n: int, seed: int = 0, family: str | WorkcellFamily = "workcells") -> list[dict]:
    """``n`` scene files (mappings) drawn from a family (default ``conf/scene/workcells.yaml``)."""
    fam = family if isinstance(family, WorkcellFamily) else load_family(family)
    return fam.sample(n, seed)
