"""A family of workcells as one scene: every cell a row of numbers that the checkers, the MDP and
the replay carry as they carry a layout.

A family (:mod:`mammrl.scene.workcells`) has up to ``M`` arms and ``R`` boxes. Its **template**
is one scene of ``M`` arm slots and ``R`` box slots (and a floor wide enough for every cell);
a **cell** is a float array ``(M + R, 9)``:

- rows ``0 .. M-1``, one per arm slot: base position xyz, then ``1, 1, 1`` (the arm is there)
  or ``0, 0, 0`` (the slot is empty), then the base's URDF rpy;
- rows ``M .. M+R-1``, one per box slot: centre xyz, full size xyz, rpy, as a layout's row
  (:mod:`mammrl.scene.layouts`); an empty slot is all zeros (size 0).

An empty arm slot's joints take no part in the cell: the kernel parks its base far from
everything (``PARK``), so that its boxes meet nothing whatever its joints, and the MDP keeps
those joints still (:meth:`CellSpace.joint_mask`). An empty box slot is parked likewise. So a
cell of 2 arms and a cell of 6 share one configuration space (``M`` arms' joints), one replay
and one network. Moving or turning a whole cell about z changes nothing in joint space, so
:meth:`CellSpace.encode` puts the mean of a cell's bases at the origin.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import torch

from mammrl.scene.kinematics import Base
from mammrl.scene.layouts import LayoutError, per_query, rpy_matrices
from mammrl.scene.scene import Scene
from mammrl.scene.spec import (
    ArmSpec,
    ObstacleSpec,
    SceneSpec,
    load_scene_config,
    parse_scene_spec,
    rpy_matrix,
)
from mammrl.scene.workcells import WorkcellError, WorkcellFamily, is_floor

__all__ = [
    "PARK",
    "CellScene",
    "CellSpace",
    "load_cell_scene",
    "matrix_rpy",
    "scene_from_config",
    "template_spec",
]

#: metres from the origin where empty arm and box slots are parked (3 m apart from each other)
PARK = 100.0
_PARK_GAP = 3.0
#: the template's floor: its top as the family sampler's, wide enough for a row of 6 at 0.4 m
FLOOR_HALF = 3.0


def matrix_rpy(rot: np.ndarray) -> np.ndarray:
    """URDF roll, pitch, yaw (..., 3) of rotations (..., 3, 3): the inverse of ``rpy_matrix``."""
    rot = np.asarray(rot, dtype=np.float64)
    pitch = -np.arcsin(np.clip(rot[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(rot[..., 2, 1], rot[..., 2, 2])
    yaw = np.arctan2(rot[..., 1, 0], rot[..., 0, 0])
    return np.stack([roll, pitch, yaw], -1)


def _rot(row: np.ndarray) -> tuple[tuple[float, ...], ...]:
    """The rotation of a row's rpy (columns 6-8), as a spec holds it."""
    return tuple(tuple(float(x) for x in r) for r in rpy_matrix(*row[6:9]))


def template_spec(family: WorkcellFamily) -> SceneSpec:
    """The family's template: ``M`` arms on a ring (the hex cell's radius, each facing its
    centre; every cell gives its own bases), ``R`` box slots and the floor."""
    m, r = family.arms[1], family.boxes[1]
    radius = max(family.radius)
    arms = []
    for i in range(m):
        a = 2 * math.pi * i / m
        rot = rpy_matrix(0.0, 0.0, a + math.pi)
        arms.append(
            ArmSpec(
                f"arm{i + 1}",
                family.arm_type,
                (radius * math.cos(a), radius * math.sin(a), 0.0),
                tuple(map(tuple, rot)),
            )
        )
    eye = tuple(map(tuple, np.eye(3)))
    # the slots are randomised obstacles of the template, so that the kernel takes their boxes
    # per row; their ranges are never read (a cell's rows are checked by CellSpace)
    slots = [
        ObstacleSpec(
            f"box{j + 1}",
            (PARK + _PARK_GAP * j, -PARK, 1.0),
            (0.01,) * 3,
            eye,
            (0.0, 0.0, 0.0),
            (("x", PARK, PARK + 10.0, ""),),
        )  # fmt: skip
        for j in range(r)
    ]
    floor = ObstacleSpec("floor", (0.0, 0.0, -0.002), (2 * FLOOR_HALF, 2 * FLOOR_HALF, 0.002), eye)
    return SceneSpec(
        f"{family.name}_template",
        {family.arm_type: family.arm_spec},
        tuple(arms),
        (*slots, floor),
    )


class CellSpace:
    """The cells of a family as rows ``(M + R, 9)`` (the module docstring's format): encoding a
    cell's scene, decoding rows back to it, and what the kernel and the MDP read from rows."""

    def __init__(
        self, family: WorkcellFamily, template: SceneSpec, nominal: SceneSpec | np.ndarray | None = None
    ):
        """``nominal``: the cell a reset without cells uses, a scene or its rows (the family
        file's own member; None: the family's first drawn cell of seed 0)."""
        self.family, self.template = family, template
        self.num_arms, self.num_boxes = family.arms[1], family.boxes[1]
        self.shape = (self.num_arms + self.num_boxes, 9)
        self.dof_per_arm = family.arm_spec.dof
        self.names = [a.name for a in template.arms] + [o.name for o in template.obstacles[: self.num_boxes]]
        self.moving: list[int] = []
        j = np.arange(self.num_arms)
        k = np.arange(self.num_boxes)
        self._arm_park = np.stack([PARK + _PARK_GAP * j, np.full(len(j), PARK), np.zeros(len(j))], -1)
        self._box_park = np.stack([PARK + _PARK_GAP * k, np.full(len(k), -PARK), np.ones(len(k))], -1)
        if nominal is None:
            nominal = family.sample_specs(1, seed=0)[0]
        rows = isinstance(nominal, np.ndarray)
        self.nominal = np.array(nominal, dtype=np.float64) if rows else self.encode(nominal)

    # ------------------------------------------------------------------ cells and rows

    def encode(self, spec: SceneSpec) -> np.ndarray:
        """(M + R, 9) float64 rows of one cell (a scene of the family's arm type), its bases'
        mean at the origin. Its floor is not encoded: the template's stands in for it. Raises
        :class:`LayoutError` naming what does not fit (arm type, arm or box count)."""
        wrong = [f"{a.name} ({a.type})" for a in spec.arms if a.type != self.family.arm_type]
        if wrong:
            raise LayoutError(
                f"scene {spec.name!r}: arms {wrong} are not of the family's arm type {self.family.arm_type!r}"
            )
        boxes = [o for o in spec.obstacles if not is_floor(o)]
        if not 1 <= len(spec.arms) <= self.num_arms or len(boxes) > self.num_boxes:
            raise LayoutError(
                f"scene {spec.name!r} has {len(spec.arms)} arms and {len(boxes)} boxes; family "
                f"{self.family.name!r} holds up to {self.num_arms} arms and {self.num_boxes} boxes"
            )
        if any(o.motion is not None or o.random for o in boxes):
            raise LayoutError(f"scene {spec.name!r}: a cell's boxes are fixed (no 'random:' or 'motion:')")
        centre = np.mean([a.pos for a in spec.arms], axis=0) * np.array([1.0, 1.0, 0.0])
        rows = np.zeros(self.shape)
        for i, a in enumerate(spec.arms):
            rows[i] = (*(np.asarray(a.pos) - centre), 1.0, 1.0, 1.0, *matrix_rpy(a.rot))
        for j, o in enumerate(boxes):
            rows[self.num_arms + j] = (*(np.asarray(o.center) - centre), *o.size, *matrix_rpy(o.rot))
        return rows

    def decode(self, rows: Any, name: str = "cell") -> SceneSpec:
        """The scene of one cell (M + R, 9): its arms and boxes and the template's floor."""
        t = self.as_tensor(rows, "decode: rows")
        if len(t) != 1:
            raise LayoutError(f"decode takes one cell, shape {self.shape}, got {len(t)}")
        r = t[0].numpy()
        arm_type = self.family.arm_type
        arms = tuple(
            ArmSpec(f"arm{i + 1}", arm_type, tuple(map(float, r[i, 0:3])), _rot(r[i]))
            for i in np.flatnonzero(r[: self.num_arms, 3] > 0)
        )
        box_rows = r[self.num_arms :]
        boxes = tuple(
            ObstacleSpec(
                f"box{j + 1}",
                tuple(map(float, box_rows[j, 0:3])),
                tuple(map(float, box_rows[j, 3:6])),
                _rot(box_rows[j]),
            )
            for j in np.flatnonzero(box_rows[:, 3] > 0)
        )
        floor = self.template.obstacles[-1]
        return dataclasses.replace(self.template, name=name, arms=arms, obstacles=(*boxes, floor))

    def fixed_spec(self, spec: SceneSpec, layout: Any) -> SceneSpec:
        """One cell's own scene (:meth:`decode`); ``spec``, the template's, is not needed."""
        return self.decode(layout)

    def as_tensor(
        self, rows: Any, name: str = "cell", dtype=torch.float64, device="cpu", batch: int | None = None
    ) -> torch.Tensor:
        """``rows`` as a (B, M + R, 9) tensor after the checks of the format (shape, finite
        values, an arm slot's flags all 0 or all 1 and at least one arm, a box slot empty or of
        sizes > 0); ``batch`` repeats one cell for every query. Raises :class:`LayoutError`."""
        try:
            t = rows if torch.is_tensor(rows) else torch.from_numpy(np.array(rows, dtype=np.float64))
        except (TypeError, ValueError):
            raise LayoutError(
                f"{name} must be a float array of shape {self.shape}, got {rows!r:.80}"
            ) from None
        if t.dim() == 2:
            t = t.unsqueeze(0)
        if t.dim() != 3 or tuple(t.shape[1:]) != self.shape:
            raise LayoutError(
                f"{name} must have shape {self.shape} or (B, *{self.shape}): {self.num_arms} arm slots "
                f"(base xyz, 1 1 1 or 0 0 0, rpy) then {self.num_boxes} box slots (centre, size, rpy); "
                f"got {tuple(t.shape)}"
            )
        t = t.to(torch.float64)
        if not bool(torch.isfinite(t).all()):
            bad = torch.nonzero(~torch.isfinite(t).reshape(len(t), -1).all(-1)).flatten()[:10].tolist()
            raise LayoutError(f"{name}: cells {bad} contain NaN or inf")
        flags = t[:, : self.num_arms, 3:6]
        ok_arms = ((flags == 0) | (flags == 1)).all(-1) & (flags == flags[..., :1]).all(-1)
        sizes = t[:, self.num_arms :, 3:6]
        ok_boxes = (sizes > 0).all(-1) | (t[:, self.num_arms :] == 0).all(-1)
        bad = ~(ok_arms.all(-1) & ok_boxes.all(-1) & (flags[..., 0] == 1).any(-1))
        if bool(bad.any()):
            rows_bad = torch.nonzero(bad).flatten()[:10].tolist()
            raise LayoutError(
                f"{name}: cells {rows_bad} are malformed: an arm slot's columns 3-5 are 1 1 1 (an arm) "
                "or 0 0 0 (empty), at least one arm; a box slot has sizes > 0 or is all zeros (empty)"
            )
        return per_query(t, batch, f"{name}: expected one cell").to(dtype=dtype, device=device)

    def check(
        self, rows: Any, allow_outside: bool = False, name: str = "obstacles", batch: int | None = None
    ) -> tuple[torch.Tensor, np.ndarray]:
        """(the cells as a float64 (B, M + R, 9) tensor, bool (B,) cells outside the family),
        after :meth:`as_tensor`'s checks; each distinct cell goes through the family's rule
        (:meth:`~mammrl.scene.workcells.WorkcellFamily.problems`). A cell outside is an error
        naming what is out of range, unless ``allow_outside``, when it is flagged."""
        t = self.as_tensor(rows, name, batch=batch)
        distinct, inverse = np.unique(t.numpy().reshape(len(t), -1), axis=0, return_inverse=True)
        problems = [self.family.problems(self.decode(r.reshape(self.shape))) for r in distinct]
        outside = np.array([bool(p) for p in problems])[inverse.reshape(-1)]
        if outside.any() and not allow_outside:
            first = int(np.argmax(outside))
            lines = problems[int(inverse.reshape(-1)[first])]
            raise LayoutError(
                f"{name}: cells {np.flatnonzero(outside)[:10].tolist()} are outside family "
                f"{self.family.name!r}; cell {first}: "
                + "; ".join(lines)
                + "; pass allow_outside=True to plan outside the trained family anyway"
            )
        return t, outside

    # ------------------------------------------------------------------ what the kernel and MDP read

    def arms_present(self, rows: torch.Tensor) -> torch.Tensor:
        """bool (B, M): the arm slots that hold an arm."""
        return rows[..., : self.num_arms, 3] > 0

    def boxes_present(self, rows: torch.Tensor) -> torch.Tensor:
        """bool (B, R): the box slots that hold a box."""
        return rows[..., self.num_arms :, 3] > 0

    def joint_mask(self, rows: torch.Tensor) -> torch.Tensor:
        """bool (B, dof): the joints of the arms that are there (the others stay still)."""
        return self.arms_present(rows).repeat_interleave(self.dof_per_arm, dim=-1)

    def kernel_inputs(self, rows: torch.Tensor) -> tuple[torch.Tensor, Base]:
        """The template kernel's inputs for cells (B, M + R, 9): the box slots as a layout
        (B, R, 9) and the bases (rotations (M, 3, 3, B), positions (M, 3, B)), the empty slots
        parked."""
        arms, boxes = rows[:, : self.num_arms], rows[:, self.num_arms :].clone()
        here = self.arms_present(rows)
        park = torch.as_tensor(self._arm_park, dtype=rows.dtype, device=rows.device)
        pos = torch.where(here[..., None], arms[..., 0:3], park)
        rpy = torch.where(here[..., None], arms[..., 6:9], torch.zeros_like(arms[..., 6:9]))
        rot = rpy_matrices(rpy)
        empty = ~self.boxes_present(rows)
        if bool(empty.any()):
            box_park = torch.as_tensor(self._box_park, dtype=rows.dtype, device=rows.device)
            filler = torch.cat([box_park, torch.full_like(box_park, 0.01), torch.zeros_like(box_park)], -1)
            boxes = torch.where(empty[..., None], filler.expand_as(boxes), boxes)
        return boxes, (rot.permute(1, 2, 3, 0), pos.permute(1, 2, 0))


class CellScene(Scene):
    """The template scene of a family: every check takes ``obstacles=`` cells (B, M + R, 9) or
    one cell, and decides each configuration in its row's cell. Checks run in the torch
    kernel (the compiled checker knows fixed bases only)."""

    def __init__(
        self,
        family: WorkcellFamily,
        device: torch.device | str = "cpu",
        dtype: torch.dtype = torch.float32,
        chunk_size: int | None = None,
        tables=None,
        nominal: SceneSpec | np.ndarray | None = None,
    ):
        self.family = family
        super().__init__(template_spec(family), device, dtype, chunk_size, compiled=False, tables=tables)
        self.cells = CellSpace(family, self.spec, nominal)
        self.layouts = self.cells  # what every consumer of obstacles= reads: the cells' rows

    @property
    def compiled(self):
        raise LayoutError(
            f"scene {self.name!r} is a family's template: the compiled checker knows fixed bases only; "
            "a planner of one workcell plans a cell in its own scene (with_obstacles)"
        )

    def to(self, device: torch.device | str) -> CellScene:
        dev = torch.device(device)
        chunk = self.chunk_size if dev.type == self.device.type else None
        return CellScene(self.family, dev, self.dtype, chunk, self.tables, nominal=self.cells.nominal)

    def sample_layouts(self, n: int, seed: int = 0, generator: torch.Generator | None = None) -> np.ndarray:
        """(n, M + R, 9) float64 cells drawn from the family (seeded by ``seed``, or by a draw of
        ``generator``): every one a member, by the family's own sampler."""
        if generator is not None:
            seed = int(torch.randint(2**62, (1,), generator=generator, device=generator.device))
        drawn = self.family.sample_specs(n, seed=int(seed))
        if not drawn:
            return np.zeros((0, *self.cells.shape))
        return np.stack([self.cells.encode(c) for c in drawn])

    def joint_mask(self, obstacles: Any) -> torch.Tensor:
        return self.cells.joint_mask(self.cells.as_tensor(obstacles, dtype=self.dtype, device=self.device))

    def _rows_layout(self, obstacles: Any, batch: int, name: str = "obstacles"):
        if obstacles is None:
            raise LayoutError(
                f"scene {self.name!r} is a family's template: every check needs obstacles= cells "
                f"of shape {self.cells.shape} (mammrl.scene.cells)"
            )
        t = self.cells.as_tensor(obstacles, name, self.dtype, self.device, batch)
        return self._kernel.layout_geometry(*self.cells.kernel_inputs(t))

    def collide_unchecked(self, q: torch.Tensor, obstacles: torch.Tensor | None = None) -> torch.Tensor:
        return self._kernel.collide(q, lay=self._rows_layout(obstacles, q.shape[0]))

    def layout_blocked(self, layout: Any) -> np.ndarray:
        """bool (B,): cells where a base meets a box or another base."""
        t = self.cells.as_tensor(layout, dtype=self.dtype, device=self.device)
        return self._kernel.layout_geometry(*self.cells.kernel_inputs(t)).blocked.cpu().numpy()

    def cell_scene(self, cell: Any, name: str = "cell") -> Scene:
        """One cell (M + R, 9) as a scene of its own: its arms' joints only (``joint_mask`` says
        which of the template's). The planners that build on one workcell (PRM, the reference,
        OMPL) plan a cell there (``with_obstacles``)."""
        return Scene(self.cells.decode(cell, name), self.device, self.dtype, self.chunk_size)

    def with_obstacles(self, layout: Any) -> Scene:
        return self.cell_scene(layout)


def load_cell_scene(
    name_or_path: str = "workcells", device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32
) -> CellScene:
    """The template scene of the family a scene file declares (its ``cell:`` section), with the
    file's own cell as the nominal one."""
    data = load_scene_config(name_or_path)
    if "cell" not in data:
        raise WorkcellError(f"scene {name_or_path!r} declares no family (no 'cell:' section)")
    return scene_from_config(data, device, str(name_or_path), dtype)


def scene_from_config(
    data: Any,
    device: torch.device | str = "cpu",
    source: str = "<config>",
    dtype: torch.dtype = torch.float32,
) -> Scene:
    """The scene of a config's scene section (a mapping, as ``conf/scene`` files read): a
    :class:`CellScene` when it declares a family (``cell:``), else the one cell it is."""
    spec = parse_scene_spec(data, source=source)
    if "cell" not in data:
        return Scene(spec, device=device, dtype=dtype)
    family = WorkcellFamily.parse(data["cell"], spec.arm_types, spec.name)
    # the file's own cell is the nominal one while it is a member (a curriculum's stage may
    # narrow the ranges past it: then the family's first drawn cell)
    return CellScene(family, device, dtype, nominal=None if family.problems(spec) else spec)
