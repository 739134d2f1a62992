"""The :class:`Scene`: limits, box poses, batched collision checking and segment validation.

Data flow of a collision query on a batch of configurations ``q`` (B, dof):
forward kinematics -> world boxes (B, K) -> per checked pair, an AABB broad phase ->
the 15-axis separating-axis test on the surviving (configuration, pair) entries only.
Pairs that cannot touch for any q inside the joint limits (their reachable AABBs, bounded
by interval arithmetic, are disjoint) are left out of that fast path, and pairs of two
static boxes (bases, obstacles) are tested once, when the scene is built. Configurations
outside the limits are rare (the MDP rejects them first) and take an exact path that tests
every pair, so ``in_collision`` is exact everywhere.

Segment checks are certified: ``segment_valid`` checks points along each segment with every
moving box inflated by how far any of its points can travel over the stretch of the segment
around the point (``mammrl.scene.bounds.lever_arms``), so a free point proves that stretch
free, not just the point itself.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mammrl.scene.bounds import arm_box_aabbs, lever_arms
from mammrl.scene.collision import obb_intersect
from mammrl.scene.kinematics import Kinematics
from mammrl.scene.layouts import LayoutError, LayoutSpace
from mammrl.scene.spec import BASE_FRAME, ObstacleSpec, SceneError, SceneSpec, load_scene_spec, rpy_matrix
from mammrl.validation import as_batch, check_segments

__all__ = ["Scene", "load_scene"]

_BROAD_MARGIN = 1e-5  # metres; keeps the broad phase conservative against the SAT's eps
#: metres: the most a certified segment check inflates a box by; an interval whose boxes would
#: need more is halved first (the pairs such a check tests are chosen for this margin)
MAX_SWEEP_MARGIN = 0.05
#: metres added to every certified inflation: covers the rounding of float32 kinematics
ROUNDING_MARGIN = 1e-6
#: configurations up to which ``is_valid`` takes the compiled checker (beyond, the batched kernel)
_COMPILED_BATCH = 32


@dataclass(frozen=True)
class _Pairs:
    """The kernel's pair lists (kernel box order, the moving box first): pairs the SAT
    decides (sat_a, sat_b), and pairs an AABB overlap already decides (aabb_a, aabb_b)."""

    sat_a: torch.Tensor
    sat_b: torch.Tensor
    aabb_a: torch.Tensor
    aabb_b: torch.Tensor


@dataclass(frozen=True)
class _Layout:
    """Per-row boxes of the randomised obstacles, batch-last: centres (R, 3, B), rotations
    (R, 3, 3, B), half sizes (R, 3, B), world AABB half extents (R, 3, B); and bool (B,): the
    layouts whose obstacles meet a fixed box of an arm (then every configuration collides)."""

    centre: torch.Tensor
    rot: torch.Tensor
    half: torch.Tensor
    ext: torch.Tensor
    blocked: torch.Tensor

    def rows(self, i: slice | torch.Tensor) -> _Layout:
        return _Layout(
            self.centre[..., i], self.rot[..., i], self.half[..., i], self.ext[..., i], self.blocked[i]
        )


@dataclass(frozen=True)
class BoxInfo:
    name: str  # "arm1/link2" or an obstacle's name
    arm: int  # arm index, -1 for obstacles
    static: bool  # pose independent of q (arm bases before any joint, obstacles)


class Scene:
    """A multi-arm scene in torch: every method is batched over configurations (B, dof).

    Boxes are ordered arm-major (each arm's boxes in its type's order), then obstacles.
    """

    def __init__(
        self,
        spec: SceneSpec,
        device: torch.device | str = "cpu",
        dtype: torch.dtype = torch.float32,
        chunk_size: int | None = None,
        compiled: bool | None = None,
    ):
        self.spec, self.name = spec, spec.name
        # segment checks, and point checks of a few configurations, run compiled on a CPU
        cpu = torch.device(device).type == "cpu"
        if compiled and not cpu:
            raise ValueError(
                f"compiled=True needs a CPU scene (the compiled checker runs on the CPU), got {device}"
            )
        self.use_compiled = cpu if compiled is None else bool(compiled)
        self._compiled = None
        self.device, self.dtype = torch.device(device), dtype
        # Small chunks keep the batch-last temporaries in cache on a CPU; a GPU wants big ones.
        self.chunk_size = int(chunk_size or (8192 if self.device.type == "cpu" else 262144))
        self.kinematics = Kinematics(spec, self.device, dtype)
        self.dof = self.kinematics.dof
        self.eps = spec.sat_eps

        names, low, high = zip(*spec.joints(), strict=True)
        self.joint_names: list[str] = list(names)
        self.joint_low = torch.tensor(low, dtype=dtype, device=self.device)
        self.joint_high = torch.tensor(high, dtype=dtype, device=self.device)
        joints = spec.joint_specs()  # limits of timed trajectories (mammrl.trajectory), (dof,)
        self.velocity_limits = torch.tensor([j.velocity for j in joints], dtype=dtype, device=self.device)
        self.acceleration_limits = torch.tensor(
            [j.acceleration for j in joints], dtype=dtype, device=self.device
        )
        self.arm_names = [a.name for a in spec.arms]

        #: the layout distribution (None: every obstacle fixed); see :mod:`mammrl.scene.layouts`
        self.layouts = LayoutSpace(spec) if spec.randomised else None
        self.box_info = self._box_table()
        self.box_names = [b.name for b in self.box_info]
        half = [np.asarray(b.size) / 2 for a in spec.arms for b in spec.arm_types[a.type].boxes]
        half += [np.asarray(o.size) / 2 for o in spec.obstacles]
        self.half_sizes = torch.tensor(np.array(half), dtype=dtype, device=self.device)
        self.num_arm_boxes = spec.box_offsets()[-1]
        self._half_t = self.half_sizes.T.contiguous()  # (3, K)
        self._obstacle_centres = torch.tensor(
            np.array([o.center for o in spec.obstacles]).reshape(-1, 3, 1), dtype=dtype, device=self.device
        )
        self._obstacle_rots = torch.tensor(
            np.array([o.rot for o in spec.obstacles]).reshape(-1, 3, 3, 1), dtype=dtype, device=self.device
        )

        #: public box indices of the randomised obstacles, in layout order
        self.layout_boxes = [self.num_arm_boxes + i for i in spec.randomised]
        self.pairs = spec.checked_pairs()
        self.pair_names = [(self.box_names[a], self.box_names[b]) for a, b in self.pairs]
        self._check_static_pairs()
        lo, hi = self._reachable_aabbs()
        # The pairs that some q inside the limits can bring into contact: the only ones tested.
        self.live_pairs = self._live_pairs(lo, hi, _BROAD_MARGIN)
        # Of those, pairs whose AABB overlap already decides intersection skip the SAT.
        self.aabb_exact_pairs = [(a, b) for a, b in self.live_pairs if self._aabb_is_exact(a, b, lo, hi)]
        self._init_hot_path()
        self._exact = self._pair_lists(self.live_pairs)
        # Certified checks inflate each box by up to MAX_SWEEP_MARGIN, which grows its AABB by
        # up to sqrt(3) times that: pairs that close can then touch too, and all go to the SAT.
        #: the pairs a certified segment check tests
        self.certified_pairs = self._live_pairs(lo, hi, 2 * math.sqrt(3) * MAX_SWEEP_MARGIN)
        self._certified = self._pair_lists(self.certified_pairs, aabb_decided=False)
        moving = [self.spec.box_offsets()[arm] + k for arm, k in self.kinematics.moving_boxes]
        #: (K_arm, dof): metres per radian a point of each arm box can travel (bounds.lever_arms)
        self.lever_arms = torch.tensor(lever_arms(spec), dtype=dtype, device=self.device)
        self._lever_moving = self.lever_arms[moving].contiguous()  # (D, dof), kernel order

    def _live_pairs(self, lo: list[np.ndarray], hi: list[np.ndarray], margin: float) -> list[tuple[int, int]]:
        return [
            (a, b)
            for a, b in self.pairs
            if not (self.box_info[a].static and self.box_info[b].static)
            and self._can_touch(a, b, lo, hi, margin)
        ]

    def _pair_lists(self, live: list[tuple[int, int]], aabb_decided: bool = True) -> _Pairs:
        """The kernel's pair lists; ``aabb_decided=False`` leaves every pair to the SAT (an
        inflated box can reach past the footprint that made an AABB overlap decisive)."""

        def index(pairs, k):
            return torch.tensor([p[k] for p in pairs], dtype=torch.long, device=self.device)

        decided = self.aabb_exact_pairs if aabb_decided else []
        aabb = self._internal_pairs([p for p in live if p in decided])
        sat = self._internal_pairs([p for p in live if p not in decided])
        return _Pairs(index(sat, 0), index(sat, 1), index(aabb, 0), index(aabb, 1))

    def _init_hot_path(self) -> None:
        """The collision kernel's own box order: the moving boxes (in the kinematics' hot-path
        order), then the static ones (bases, obstacles), whose geometry is computed once here."""
        first = self.spec.box_offsets()
        moving = [first[arm] + k for arm, k in self.kinematics.moving_boxes]
        assert all(not self.box_info[i].static for i in moving)
        static = [i for i in range(len(self.box_info)) if i not in set(moving)]
        order = moving + static
        self._num_moving = len(moving)
        self._internal = {public: internal for internal, public in enumerate(order)}
        order_t = torch.tensor(order, dtype=torch.long, device=self.device)
        self._half_internal = self.half_sizes[order_t].T.contiguous()  # (3, K)
        centres, rots, _ = self.boxes(torch.zeros(1, self.dof, dtype=self.dtype, device=self.device))
        sc, sr = centres[0, order_t[len(moving) :]], rots[0, order_t[len(moving) :]]  # (S, 3), (S, 3, 3)
        self._static_centre = sc.unsqueeze(-1)  # (S, 3, 1)
        self._static_ext = (
            (sr.abs() * self.half_sizes[order_t[len(moving) :]].unsqueeze(-2)).sum(-1).unsqueeze(-1)
        )
        self._static_rot = sr.permute(1, 2, 0).contiguous()  # (3, 3, S)
        frame = self.kinematics.moving_box_frame
        self._box_frame = torch.cat((frame, torch.zeros(len(static), dtype=torch.long, device=self.device)))
        # the randomised obstacles: their places among the static boxes, and per kernel box its
        # layout row (-1: not randomised)
        self._lay_static = torch.tensor(
            [self._internal[b] - len(moving) for b in self.layout_boxes], dtype=torch.long, device=self.device
        )
        lay_row = torch.full((len(order),), -1, dtype=torch.long, device=self.device)
        for row, b in enumerate(self.layout_boxes):
            lay_row[self._internal[b]] = row
        self._lay_row = lay_row
        # pairs of a fixed arm box (a base) and a randomised obstacle: static for a layout, so
        # no kernel tests them; each layout is tested once (_Layout.blocked)
        static_arm = {i for i, b in enumerate(self.box_info) if b.static and b.arm >= 0}
        base_pairs = [(a, b) for a, b in self.pairs if a in static_arm and b in self.layout_boxes]
        c0, r0 = self._world_boxes_t(torch.zeros(self.dof, 1, dtype=self.dtype, device=self.device))
        fixed = torch.tensor([a for a, _ in base_pairs], dtype=torch.long, device=self.device)
        self._base_boxes = (
            c0[fixed, :, 0],
            r0[fixed, :, :, 0],
            self.half_sizes[fixed],
        )  # (P, 3), (P, 3, 3), (P, 3)
        self._base_rows = torch.tensor(
            [self.layout_boxes.index(b) for _, b in base_pairs], dtype=torch.long, device=self.device
        )

    def _internal_pairs(self, pairs: list[tuple[int, int]]) -> list[tuple[int, int]]:
        """Public box pairs in the kernel's order, the moving box first."""
        out = []
        for a, b in pairs:
            ia, ib = self._internal[a], self._internal[b]
            out.append((ia, ib) if ia < self._num_moving else (ib, ia))
        return out

    # ------------------------------------------------------------------ construction helpers

    def _box_table(self) -> list[BoxInfo]:
        infos = []
        for ai, arm in enumerate(self.spec.arms):
            frames = self.spec.arm_types[arm.type].frames
            first_joint = next(i for i, f in enumerate(frames) if f.joint is not None)
            static = {BASE_FRAME, *(f.name for f in frames[:first_joint])}
            for b in self.spec.arm_types[arm.type].boxes:
                infos.append(BoxInfo(f"{arm.name}/{b.name}", ai, b.frame in static))
        infos += [BoxInfo(o.name, -1, True) for o in self.spec.obstacles]
        return infos

    def _reachable_aabbs(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per box, conservative world AABBs over the joint range: (S, 3) lo and hi, one row per
        sub-box of its arm's joint space (see :mod:`mammrl.scene.bounds`); one row for obstacles."""
        lo, hi = [], []
        for ai, arm in enumerate(self.spec.arms):
            n = self.spec.arm_types[arm.type].dof
            splits = max(2, round(4096 ** (1 / n)))
            l, h = arm_box_aabbs(self.spec, ai, splits)
            lo += list(l.transpose(1, 0, 2))
            hi += list(h.transpose(1, 0, 2))
        reach = self.layouts.reach() if self.layouts is not None else None
        for i, o in enumerate(self.spec.obstacles):
            if o.random:  # every box the distribution can put there
                row = self.spec.randomised.index(i)
                lo.append(reach[0][row][None])
                hi.append(reach[1][row][None])
                continue
            ext = np.abs(np.asarray(o.rot)) @ (np.asarray(o.size) / 2)
            lo.append((np.asarray(o.center) - ext)[None])
            hi.append((np.asarray(o.center) + ext)[None])
        return lo, hi

    def _can_touch(
        self, a: int, b: int, lo: list[np.ndarray], hi: list[np.ndarray], margin: float = _BROAD_MARGIN
    ) -> bool:
        """False only if boxes a and b are more than ``margin`` apart (per axis) for every q
        inside the limits. Boxes of one arm are compared sub-box by sub-box (same joints),
        others by their reachable hulls."""
        same_arm = self.box_info[a].arm == self.box_info[b].arm >= 0
        la, ha, lb, hb = lo[a], hi[a], lo[b], hi[b]
        if not same_arm:
            la, ha, lb, hb = la.min(0), ha.max(0), lb.min(0), hb.max(0)
        overlap = ((la <= hb + margin) & (lb <= ha + margin)).all(-1)
        return bool(np.any(overlap))

    def _aabb_is_exact(self, a: int, b: int, lo: list[np.ndarray], hi: list[np.ndarray]) -> bool:
        """True if box a meets obstacle b exactly when their world AABBs overlap: b is
        world-aligned and, on two axes, contains everything a can reach. Then a's AABB
        overlapping b on the third axis means a point of a (convex, so its projection on
        that axis is its AABB's interval) lies at a height inside b and above b's footprint."""
        if self.box_info[b].arm != -1 or self.box_info[a].static:
            return False
        obstacle = self.spec.obstacles[b - self.num_arm_boxes]
        if obstacle.random or not np.allclose(obstacle.rot, np.eye(3)):
            return False
        reach_lo, reach_hi = lo[a].min(0), hi[a].max(0)
        inside = (reach_lo >= lo[b][0]) & (reach_hi <= hi[b][0])
        return int(inside.sum()) >= 2

    def _check_static_pairs(self) -> None:
        static = [(a, b) for a, b in self.pairs if self.box_info[a].static and self.box_info[b].static]
        if not static:
            return
        zero = torch.zeros(self.dof, 1, dtype=self.dtype, device=self.device)
        hit = self._pair_test(*self._world_boxes_t(zero), [a for a, _ in static], [b for _, b in static])
        if bool(hit.any()):
            bad = [self.pair_names[self.pairs.index(static[i])] for i in torch.nonzero(hit[:, 0]).flatten()]
            raise SceneError(f"scene {self.name!r} is in collision for every q: static boxes {bad} intersect")

    # ------------------------------------------------------------------ public API

    def to(self, device: torch.device | str) -> Scene:
        """The same scene with its tensors on ``device``, and its options as
        :meth:`with_obstacles` keeps them: on a device of the same kind (CPU to CPU, GPU to
        GPU) its ``chunk_size`` and compiled checker stay as they are. On the other kind the
        chunk size is that kind's default (it is tuned per kind: cache-sized on a CPU, large on
        a GPU), and the compiled checker, which runs on the CPU only, is off on a GPU and on by
        default on a CPU."""
        dev = torch.device(device)
        if dev.type == self.device.type:
            return Scene(self.spec, dev, self.dtype, self.chunk_size, self.use_compiled)
        return Scene(self.spec, dev, self.dtype, None, None if dev.type == "cpu" else False)

    # ------------------------------------------------------------------ layouts

    def _layouts_or_fail(self) -> LayoutSpace:
        if self.layouts is None:
            raise LayoutError(
                f"scene {self.name!r} has no randomised obstacles: it takes no layout (obstacles=...); "
                "a scene file declares them with 'random:' (docs/layouts.md)"
            )
        return self.layouts

    def sample_layouts(self, n: int, seed: int = 0, generator: torch.Generator | None = None) -> np.ndarray:
        """(n, K, 9) float64 layouts drawn from the scene's distribution (seeded by ``seed``, or
        drawn from ``generator``). A draw whose obstacle meets a fixed part of an arm (then
        every configuration collides) is drawn again."""
        space = self._layouts_or_fail()
        if generator is None:
            generator = torch.Generator().manual_seed(int(seed))
        out = space.sample(n, generator)
        for _ in range(1000):
            bad = self._layout_geometry(out.to(self.device)).blocked.to(out.device)
            if not bool(bad.any()):
                return out.cpu().numpy()
            out[bad] = space.sample(int(bad.sum()), generator)
        raise RuntimeError(
            f"scene {self.name!r}: layouts keep meeting the arms' fixed boxes after 1000 draws"
        )

    def layout_blocked(self, layout: Any) -> np.ndarray:
        """bool (B,): layouts whose randomised obstacles meet a fixed box of an arm (its base):
        in such a layout every configuration is in collision."""
        t = self._layouts_or_fail().as_tensor(layout, dtype=self.dtype, device=self.device)
        return self._layout_geometry(t).blocked.cpu().numpy()

    def with_obstacles(self, layout: Any) -> Scene:
        """A fixed scene (no randomised obstacles) with the boxes of one layout (K, 9): for the
        planners that build on one workcell (PRM, the reference), validation and rendering."""
        space = self._layouts_or_fail()
        t = space.as_tensor(layout, "with_obstacles: layout")
        if len(t) != 1:
            raise LayoutError(f"with_obstacles takes one layout, shape {space.shape}, got {len(t)}")
        obstacles = list(self.spec.obstacles)
        for row, i in enumerate(self.spec.randomised):
            v = t[0, row].tolist()
            rot = tuple(tuple(float(x) for x in r) for r in rpy_matrix(*v[6:9]))
            obstacles[i] = ObstacleSpec(obstacles[i].name, tuple(v[0:3]), tuple(v[3:6]), rot)
        spec = dataclasses.replace(self.spec, obstacles=tuple(obstacles))
        return Scene(spec, self.device, self.dtype, self.chunk_size, self.use_compiled)

    def _rows_layout(self, obstacles: Any, batch: int, name: str = "obstacles") -> _Layout | None:
        """``obstacles`` (K, 9) or (batch, K, 9) as per-row boxes; None stays None (the nominal
        obstacles)."""
        if obstacles is None:
            return None
        t = self._layouts_or_fail().as_tensor(obstacles, name, self.dtype, self.device, batch)
        return self._layout_geometry(t)

    def _layout_geometry(self, layout: torch.Tensor) -> _Layout:
        centre, rot, half = LayoutSpace.boxes(layout.to(self.dtype))  # (B, R, ...)
        ext = (rot.abs() * half.unsqueeze(-2)).sum(-1)
        batch, pairs = len(layout), len(self._base_rows)
        blocked = torch.zeros(batch, dtype=torch.bool, device=self.device)
        if pairs and batch:  # each fixed arm box against its randomised obstacle, every row
            fc, fr, fh = self._base_boxes
            r = self._base_rows

            def flat(x):  # (P, B, ...) -> batch-last (..., P * B)
                return x.reshape(pairs * batch, *x.shape[2:]).movedim(0, -1)

            hit = obb_intersect(
                flat(fc[:, None].expand(-1, batch, -1)), flat(fr[:, None].expand(-1, batch, -1, -1)),
                flat(fh[:, None].expand(-1, batch, -1)), flat(centre[:, r].transpose(0, 1)),
                flat(rot[:, r].transpose(0, 1)), flat(half[:, r].transpose(0, 1)), self.eps,
            )  # fmt: skip
            blocked = hit.reshape(pairs, batch).any(0)
        return _Layout(
            centre.permute(1, 2, 0),
            rot.permute(1, 2, 3, 0),
            half.permute(1, 2, 0),
            ext.permute(1, 2, 0),
            blocked,
        )

    def _half_rows(self, lay: _Layout | None) -> torch.Tensor | None:
        """(K, 3, B) half sizes of every box with the layout's, or None without a layout."""
        if lay is None:
            return None
        half = self.half_sizes.unsqueeze(-1).expand(-1, -1, lay.half.shape[-1]).clone()
        half[self.layout_boxes] = lay.half
        return half

    @property
    def compiled(self):
        """The scene's checks compiled with numba, on float64 arrays (:mod:`mammrl.scene.compiled`)."""
        if self._compiled is None:
            from mammrl.scene.compiled import CompiledChecker

            self._compiled = CompiledChecker(self)
        return self._compiled

    def _q(self, q: Any, name: str = "q") -> tuple[torch.Tensor, bool]:
        return as_batch(q, self.dof, name=name, device=self.device, dtype=self.dtype)

    def frames(self, q: Any) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Per arm, world positions (B, F, 3) and rotations (B, F, 3, 3) of its frames."""
        return self.kinematics.frames(self._q(q)[0])

    def boxes(self, q: Any, obstacles: Any = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """World centres (B, K, 3), rotations (B, K, 3, 3) and half sizes (K, 3) of all boxes
        (arm boxes arm-major, then obstacles; names in ``box_names``); with ``obstacles``
        (layouts, (K, 9) or (B, K, 9)) the randomised ones are the layout's and the half sizes
        (B, K, 3)."""
        q, _ = self._q(q)
        batch = q.shape[0]
        lay = self._rows_layout(obstacles, batch)
        c, r = self._world_boxes_t(q.T, lay)
        half = self.half_sizes if lay is None else self._half_rows(lay).permute(2, 0, 1)
        return c.expand(-1, -1, batch).permute(2, 0, 1), r.expand(-1, -1, -1, batch).permute(3, 0, 1, 2), half

    def _world_boxes_t(
        self, qt: torch.Tensor, lay: _Layout | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Batch-last world boxes for qt (dof, B): centres (K, 3, B), rotations (K, 3, 3, B)."""
        centres, rots = self.kinematics.arm_boxes(qt)
        if len(self.spec.obstacles):
            batch = qt.shape[1]
            centres = torch.cat((centres, self._obstacle_centres.expand(-1, -1, batch)))
            rots = torch.cat((rots, self._obstacle_rots.expand(-1, -1, -1, batch)))
            if lay is not None:
                centres[self.layout_boxes] = lay.centre
                rots[self.layout_boxes] = lay.rot
        return centres, rots

    def within_limits(self, q: Any) -> torch.Tensor:
        """bool (B,): strictly inside the joint limits (a value on a limit is outside)."""
        q, batched = self._q(q)
        out = ((q > self.joint_low) & (q < self.joint_high)).all(-1)
        return out if batched else out[0]

    def in_collision(self, q: Any, obstacles: Any = None) -> torch.Tensor:
        """bool (B,) (or a 0-d bool for one (dof,) configuration): any checked box pair intersects.

        ``obstacles``: a layout (K, 9) for every row, or (B, K, 9), one per row, of a scene with
        randomised obstacles (:mod:`mammrl.scene.layouts`); None: the nominal obstacles. The
        same holds for every check below."""
        q, batched = self._q(q)
        out = self._collide(q, lay=self._rows_layout(obstacles, q.shape[0]))
        return out if batched else out[0]

    def is_valid(self, q: Any, obstacles: Any = None) -> torch.Tensor:
        """bool (B,): within the limits and collision-free."""
        q, batched = self._q(q)
        if self.use_compiled and q.shape[0] <= _COMPILED_BATCH:
            out = torch.from_numpy(
                self.compiled.is_valid(q.double().numpy(), self._layout_array(obstacles, q))
            )
        else:
            out = self._valid(q, self._rows_layout(obstacles, q.shape[0]))
        return out if batched else out[0]

    def _layout_array(self, obstacles: Any, q: torch.Tensor) -> np.ndarray | None:
        """``obstacles`` as the compiled checker's float64 array: (B, K, 9), or (1, K, 9) for
        every row; None stays None."""
        if obstacles is None:
            return None
        return self._layouts_or_fail().as_tensor(obstacles, batch=q.shape[0]).numpy()

    def colliding_pairs(self, q: Any, obstacles: Any = None) -> list[list[tuple[str, str]]]:
        """For each configuration, the names of the checked box pairs that intersect
        (every pair tested, no culling: a slow path for diagnostics and tests)."""
        q, _ = self._q(q)
        lay = self._rows_layout(obstacles, q.shape[0])
        centres, rots = self._world_boxes_t(q.T, lay)
        hit = self._pair_test(
            centres, rots, [a for a, _ in self.pairs], [b for _, b in self.pairs], self._half_rows(lay)
        )
        return [[self.pair_names[j] for j in torch.nonzero(row).flatten().tolist()] for row in hit.T]

    def _pair_test(
        self,
        centres: torch.Tensor,
        rots: torch.Tensor,
        ia: list[int],
        ib: list[int],
        half: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """bool (P, B): the separating-axis test on listed pairs for every configuration
        (``half``: (K, 3, B) half sizes per row, else the scene's)."""
        batch = centres.shape[-1]
        ia_t, ib_t = torch.tensor(ia, device=self.device), torch.tensor(ib, device=self.device)

        def side(idx):
            c = centres[idx].permute(1, 0, 2).reshape(3, -1)
            r = rots[idx].permute(1, 2, 0, 3).reshape(3, 3, -1)
            if half is None:
                h = self._half_t[:, idx].repeat_interleave(batch, dim=1)
            else:
                h = half[idx].permute(1, 0, 2).reshape(3, -1)
            return c, r, h

        return obb_intersect(*side(ia_t), *side(ib_t), self.eps).reshape(len(ia), batch)

    def segment_valid(
        self, q0: Any, q1: Any, max_step: float, certified: bool = True, obstacles: Any = None
    ) -> torch.Tensor:
        """bool (B,): every point of each straight segment q0 -> q1 is valid.

        ``certified`` (the default): True proves every configuration of the segment valid. The
        end points must be inside the limits (then every point is: the limits are a box), and
        the segment is covered by intervals, each proven free by one check at its midpoint
        with every moving box inflated by how far its points can travel in half the interval
        (``lever_arms @ |q1 - q0|`` times the interval's share; :mod:`mammrl.scene.bounds`).
        An interval starts as the whole segment and is halved while its inflation exceeds
        ``MAX_SWEEP_MARGIN`` or its check fails; one that fails at a joint-space length of at
        most ``max_step`` makes the segment invalid. Far from obstacles a move is proven with
        a few checks; near one the check is as fine as ``max_step``, and a free segment that
        passes within about ``lever_arms @ max_step / 2`` (millimetres at 0.01 rad) of an
        obstacle may be refused.

        ``certified=False`` checks the ``n + 1`` evenly spaced points alone, both ends
        included, ``n = ceil(||q1 - q0|| / max_step)``: a segment can then pass while it clips
        an obstacle between two of them.
        """
        a, batched = self._q(q0, "q0")
        b, batched_b = self._q(q1, "q1")
        check_segments(max_step, a.shape, b.shape)
        lay = None if self.use_compiled else self._rows_layout(obstacles, a.shape[0])
        if self.use_compiled:
            out = torch.from_numpy(
                self.compiled.segment_valid(
                    a.double().numpy(),
                    b.double().numpy(),
                    max_step,
                    certified,
                    self._layout_array(obstacles, a),
                )
            )
        elif certified:
            out = self._certified_segments(a, b, max_step, lay)
        else:
            out = self._point_segments(a, b, max_step, lay)
        return out if batched and batched_b else out[0]

    def _certified_segments(
        self, a: torch.Tensor, b: torch.Tensor, max_step: float, lay: _Layout | None = None
    ) -> torch.Tensor:
        """``segment_valid``'s certified rule, breadth first: one batched check per halving."""
        length = torch.linalg.vector_norm(b - a, dim=-1)
        sweep = (b - a).abs() @ self._lever_moving.T  # (S, D): each box's travel over the segment
        out = (
            (a > self.joint_low) & (a < self.joint_high) & (b > self.joint_low) & (b < self.joint_high)
        ).all(-1)
        seg = torch.nonzero(out).flatten()  # the open intervals [t0, t1] of each segment
        t0 = torch.zeros(len(seg), dtype=self.dtype, device=self.device)
        t1 = torch.ones_like(t0)
        while seg.numel():
            width = t1 - t0
            margin = sweep[seg] * (width / 2).unsqueeze(-1) + ROUNDING_MARGIN
            check = margin.amax(-1) <= MAX_SWEEP_MARGIN
            free = torch.zeros_like(check)
            rows = torch.nonzero(check).flatten()
            if rows.numel():
                mid = torch.lerp(a[seg[rows]], b[seg[rows]], ((t0[rows] + t1[rows]) / 2).unsqueeze(-1))
                free[rows] = ~self._collide(
                    mid,
                    exact_outside_limits=False,
                    margin=margin[rows].T.contiguous(),
                    lay=None if lay is None else lay.rows(seg[rows]),
                )
            failed = check & ~free & (width * length[seg] <= max_step)
            out[seg[failed]] = False
            split = ~free & ~failed
            split &= out[seg]  # a segment already refused needs no more checks
            seg, lo, hi = seg[split], t0[split], t1[split]
            half = (lo + hi) / 2
            seg, t0, t1 = torch.cat((seg, seg)), torch.cat((lo, half)), torch.cat((half, hi))
        return out

    def _point_segments(
        self, a: torch.Tensor, b: torch.Tensor, max_step: float, lay: _Layout | None = None
    ) -> torch.Tensor:
        """``segment_valid(certified=False)``: the evenly spaced points alone."""
        n = torch.ceil(torch.linalg.vector_norm(b - a, dim=-1) / max_step).clamp_(min=1).long()
        counts = n + 1
        out = torch.ones(a.shape[0], dtype=torch.bool, device=self.device)
        # Group segments so that each group has about chunk_size points.
        ends = torch.cumsum(counts, 0)
        group = torch.div(ends - 1, self.chunk_size, rounding_mode="floor")
        bounds = torch.searchsorted(group, torch.arange(int(group[-1]) + 2, device=self.device)).tolist()
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=False):
            if lo == hi:
                continue
            c = counts[lo:hi]
            seg = torch.repeat_interleave(torch.arange(lo, hi, device=self.device), c)
            first = torch.cumsum(c, 0) - c
            local = torch.arange(int(c.sum()), device=self.device) - torch.repeat_interleave(first, c)
            t = (local.to(self.dtype) / n[seg].to(self.dtype)).unsqueeze(-1)
            ok = self._valid(torch.lerp(a[seg], b[seg], t), None if lay is None else lay.rows(seg))
            out[lo:hi] = (
                torch.zeros(hi - lo, dtype=torch.bool, device=self.device)
                .index_put_((seg[~ok] - lo,), torch.tensor(True, device=self.device))
                .logical_not_()
            )
        return out

    def sample_uniform(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """(n, dof) configurations uniform inside the joint limits."""
        u = torch.rand(n, self.dof, generator=generator, device=self.device, dtype=self.dtype)
        return self.joint_low + u * (self.joint_high - self.joint_low)

    def mjcf_model(self):
        """The scene as a dm_control ``mjcf.RootElement`` (see :mod:`mammrl.scene.mjcf`)."""
        from mammrl.scene.mjcf import build_mjcf

        return build_mjcf(self.spec)

    # ------------------------------------------------------------------ kernels

    def collide_unchecked(self, q: torch.Tensor, obstacles: torch.Tensor | None = None) -> torch.Tensor:
        """``in_collision`` for callers that already hold a finite (B, dof) tensor of the scene's
        dtype and device with every row inside the joint limits (the environment's hot path),
        and, if any, checked (B, K, 9) layouts of the same dtype."""
        lay = None if obstacles is None else self._layout_geometry(obstacles)
        return self._collide(q, exact_outside_limits=False, lay=lay)

    def _valid(self, q: torch.Tensor, lay: _Layout | None = None) -> torch.Tensor:
        inside = ((q > self.joint_low) & (q < self.joint_high)).all(-1)
        return inside & ~self._collide(
            q, exact_outside_limits=False, lay=lay
        )  # outside rows are invalid anyway

    def _collide(
        self,
        q: torch.Tensor,
        exact_outside_limits: bool = True,
        margin: torch.Tensor | None = None,
        lay: _Layout | None = None,
    ) -> torch.Tensor:
        qt = q.T.contiguous()
        n = self.chunk_size
        out = torch.cat(
            [
                self._collide_chunk(
                    qt[:, i : i + n],
                    None if margin is None else margin[:, i : i + n],
                    None if lay is None else lay.rows(slice(i, i + n)),
                )
                for i in range(0, qt.shape[1], n)
            ]
        )
        if not exact_outside_limits:
            return out
        # The culled pairs are unreachable only inside the limits (closed): test all pairs outside.
        outside = ((q < self.joint_low) | (q > self.joint_high)).any(-1)
        if bool(outside.any()):
            rows = torch.nonzero(outside).flatten()
            for i in range(0, len(rows), n):
                r = rows[i : i + n]
                lay_r = None if lay is None else lay.rows(r)
                centres, rots = self._world_boxes_t(q[r].T, lay_r)
                out[r] = self._pair_test(
                    centres,
                    rots,
                    [a for a, _ in self.pairs],
                    [b for _, b in self.pairs],
                    self._half_rows(lay_r),
                ).any(0)
        return out

    def _broad(
        self, qt: torch.Tensor, pairs: _Pairs, margin: torch.Tensor | None, lay: _Layout | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Boxes (batch-last, kernel order) and the broad phase. Returns centres (K, 3, B),
        the moving frames' rotations (F, 3, 3, B), bool (P_sat, B): where the world AABBs of
        a SAT pair overlap (a necessary condition), and bool (B,): configurations decided
        as colliding by an AABB-decided pair. ``margin`` (D, B) inflates the moving boxes."""
        centre, ext, frame_rot = self.kinematics.moving_box_geometry(qt)
        if margin is not None:  # the AABB of a box inflated by m grows by m * |R| 1
            row_sums = frame_rot.abs().sum(2)[self._box_frame[: self._num_moving]]  # (D, 3, B)
            ext = ext + margin.unsqueeze(1) * row_sums
        batch = qt.shape[1]
        sc, se = self._static_centre.expand(-1, -1, batch), self._static_ext.expand(-1, -1, batch)
        if lay is not None:  # each row's own randomised obstacles
            sc, se = sc.clone(), se.clone()
            sc[self._lay_static], se[self._lay_static] = lay.centre, lay.ext
        c = torch.cat((centre, sc))
        e = torch.cat((ext, se))
        lo, hi = c - e, c + e
        decided = _overlap(lo, hi, pairs.aabb_a, pairs.aabb_b).any(0)
        near = _overlap(lo - _BROAD_MARGIN, hi, pairs.sat_a, pairs.sat_b)
        return c, frame_rot, near, decided

    def _collide_chunk(
        self, qt: torch.Tensor, margin: torch.Tensor | None = None, lay: _Layout | None = None
    ) -> torch.Tensor:
        pairs = self._exact if margin is None else self._certified
        c, frame_rot, near, out = self._broad(qt, pairs, margin, lay)
        if lay is not None:
            out = out | lay.blocked
        near &= ~out  # configurations already known to collide need no SAT
        pair, cfg = torch.nonzero(near, as_tuple=True)
        if pair.numel():
            ia, ib = pairs.sat_a[pair], pairs.sat_b[pair]  # ia is always a moving box
            ct, rt = c.transpose(0, 1), frame_rot.permute(1, 2, 0, 3)  # (3, K, B), (3, 3, F, B)
            rb = rt[:, :, self._box_frame[ib], cfg]
            static_b = ib >= self._num_moving
            if bool(static_b.any()):
                rb = torch.where(static_b, self._static_rot[:, :, (ib - self._num_moving).clamp(min=0)], rb)
            ha, hb = self._half_internal[:, ia], self._half_internal[:, ib]
            if lay is not None:  # pairs with a randomised obstacle: the row's box
                row = self._lay_row[ib]
                mine = torch.nonzero(row >= 0).flatten()
                if mine.numel():
                    rb, hb = rb.clone(), hb.clone()
                    rb[:, :, mine] = lay.rot[row[mine], :, :, cfg[mine]].permute(1, 2, 0)
                    hb[:, mine] = lay.half[row[mine], :, cfg[mine]].T
            if margin is not None:
                ha = ha + margin[ia, cfg]
                hb = hb + torch.where(static_b, 0.0, margin[ib.clamp(max=self._num_moving - 1), cfg])
            hit = obb_intersect(
                ct[:, ia, cfg], rt[:, :, self._box_frame[ia], cfg], ha,
                ct[:, ib, cfg], rb, hb, self.eps,
            )  # fmt: skip
            out.index_put_((cfg[hit],), torch.tensor(True, device=self.device))
        return out


def _overlap(lo: torch.Tensor, hi: torch.Tensor, ia: torch.Tensor, ib: torch.Tensor) -> torch.Tensor:
    """bool (P, B): AABBs [lo, hi] (K, 3, B) of the pairs (ia, ib) overlap on all three axes."""
    ov = (lo.index_select(0, ia) <= hi.index_select(0, ib)) & (
        lo.index_select(0, ib) <= hi.index_select(0, ia)
    )
    return ov[:, 0] & ov[:, 1] & ov[:, 2]


def load_scene(
    name_or_path: str | Path | SceneSpec,
    device: torch.device | str = "cpu",
    dtype: torch.dtype = torch.float32,
    chunk_size: int | None = None,
    compiled: bool | None = None,
) -> Scene:
    """A :class:`Scene` from a name under ``conf/scene``, a path to a YAML file, or a spec.

    ``chunk_size`` bounds how many configurations one batched pass holds in memory
    (default 8192 on CPU, where it keeps temporaries in cache, 262144 on CUDA).
    ``compiled`` (default: on a CPU) runs segment checks, and point checks of a few
    configurations, in the compiled checker (:mod:`mammrl.scene.compiled`), in float64.
    """
    spec = name_or_path if isinstance(name_or_path, SceneSpec) else load_scene_spec(name_or_path)
    return Scene(spec, device=device, dtype=dtype, chunk_size=chunk_size, compiled=compiled)
