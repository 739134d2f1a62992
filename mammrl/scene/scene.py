"""The :class:`Scene`: limits, box poses, batched collision checking and segment validation.

A facade over the scene's parts: its tables (boxes, frame tree and checked pairs, built once:
:mod:`mammrl.scene.tables`), the batched torch kernel (:mod:`mammrl.scene.torch_kernel`), the
segment checks on it (:mod:`mammrl.scene.segments`), the compiled checker for one
configuration or a few (:mod:`mammrl.scene.compiled`) and the layout distribution
(:mod:`mammrl.scene.layouts`). ``in_collision`` is exact everywhere: configurations outside
the limits test every checked pair. Segment checks are certified by default: a free
inflated check proves a whole stretch of the segment free (:meth:`Scene.segment_valid`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mammrl.scene.layouts import MOVING_MARGIN, LayoutError, LayoutSpace
from mammrl.scene.segments import certified_segments, point_segments
from mammrl.scene.spec import SceneError, SceneSpec, load_scene_spec
from mammrl.scene.tables import SceneTables
from mammrl.scene.torch_kernel import LayoutBoxes, TorchKernel
from mammrl.validation import NUMPY_DTYPES, as_batch, check_segments

__all__ = ["Scene", "load_scene"]

#: configurations up to which ``is_valid`` takes the compiled checker (beyond, the batched kernel)
_COMPILED_BATCH = 32


class Scene:
    """A multi-arm scene in torch: every method is batched over configurations (B, dof).

    Boxes are ordered arm-major (each arm's boxes in its type's order), then obstacles.
    """

    #: a family's cells (:class:`~mammrl.scene.cells.CellSpace`) on its template scene; None here
    cells = None

    def __init__(
        self,
        spec: SceneSpec,
        device: torch.device | str = "cpu",
        dtype: torch.dtype = torch.float32,
        chunk_size: int | None = None,
        compiled: bool | None = None,
        tables: SceneTables | None = None,
    ):
        """``tables``: the spec's tables when they are already built (:meth:`to`)."""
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
        #: the boxes, frame tree and pair table both checkers use (:mod:`mammrl.scene.tables`)
        self.tables = tables = SceneTables.from_spec(spec) if tables is None else tables
        self._kernel = kernel = TorchKernel(spec, tables, self.device, dtype, self.chunk_size)
        self.kinematics, self.dof, self.eps = kernel.kinematics, kernel.dof, kernel.eps

        self.joint_names: list[str] = [name for name, _, _ in spec.joints()]
        self.joint_low, self.joint_high = kernel.joint_low, kernel.joint_high
        joints = spec.joint_specs()  # limits of timed trajectories (mammrl.trajectory), (dof,)
        self.velocity_limits = torch.tensor([j.velocity for j in joints], dtype=dtype, device=self.device)
        self.acceleration_limits = torch.tensor(
            [j.acceleration for j in joints], dtype=dtype, device=self.device
        )
        self.arm_names = [a.name for a in spec.arms]

        #: the layout distribution (None: every obstacle fixed); see :mod:`mammrl.scene.layouts`
        self.layouts = tables.layouts
        self.box_info = tables.box_info
        self.box_names = [b.name for b in self.box_info]
        self.half_sizes = kernel.half_sizes
        self.num_arm_boxes = tables.num_arm_boxes
        #: public box indices of the randomised obstacles, in layout order
        self.layout_boxes = tables.layout_boxes
        self.pairs = tables.pairs
        self.pair_names = [(self.box_names[a], self.box_names[b]) for a, b in self.pairs]
        kernel.check_static_pairs(self.name, self.pair_names)
        #: the pairs that some q inside the limits can bring into contact: the only ones tested
        self.live_pairs = tables.live_pairs
        #: of those, pairs whose AABB overlap already decides intersection (no SAT)
        self.aabb_exact_pairs = tables.aabb_exact_pairs
        #: the pairs a certified segment check tests
        self.certified_pairs = tables.certified_pairs
        #: (K_arm, dof): metres per radian a point of each arm box can travel (bounds.lever_arms)
        self.lever_arms = kernel.lever_arms
        if self.has_motion:
            self._check_motions_clear()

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
            return Scene(self.spec, dev, self.dtype, self.chunk_size, self.use_compiled, self.tables)
        return Scene(self.spec, dev, self.dtype, None, None if dev.type == "cpu" else False, self.tables)

    # ------------------------------------------------------------------ layouts

    def _layouts_or_fail(self) -> LayoutSpace:
        if self.layouts is None:
            raise LayoutError(
                f"scene {self.name!r} has no randomised obstacles: it takes no layout (obstacles=...); "
                "a scene file declares them with 'random:' (docs/layouts.md) "
                "or 'motion:' (mammrl.scene.motion)"
            )
        return self.layouts

    def sample_layouts(self, n: int, seed: int = 0, generator: torch.Generator | None = None) -> np.ndarray:
        """(n, K, 9) float64 layouts drawn from the scene's distribution (seeded by ``seed``, or
        drawn from ``generator``). A draw whose obstacle meets a fixed part of an arm (then
        every configuration collides) is drawn again."""
        if generator is None:
            generator = torch.Generator().manual_seed(int(seed))
        return self._layouts_or_fail().sample_free(
            n, generator, lambda t: self._kernel.layout_geometry(t.to(self.device)).blocked.to(t.device)
        )

    @property
    def has_motion(self) -> bool:
        """Some obstacle moves (:mod:`mammrl.scene.motion`): plans are then timed."""
        return self.layouts is not None and bool(self.layouts.moving)

    def obstacles_at(self, t: Any, phase: Any = None, layout: Any = None) -> np.ndarray:
        """(B, K, 9) float64 layouts at times ``t`` (s; a number or (B,)): the moving obstacles
        on their paths (``phase`` (K,) or (B, K) per episode, None: each range's low end), the
        other rows ``layout``'s (None: the nominal boxes). Every planner and checker takes them
        as ``obstacles=`` (:mod:`mammrl.scene.motion`)."""
        return self._layouts_or_fail().at(t, phase, layout).cpu().numpy()

    def _check_motions_clear(self) -> None:
        """Refuse a motion that takes its box through a fixed part of an arm (its base): then
        every configuration would collide at that instant. The instants checked are at most
        ``2 * MOVING_MARGIN`` of travel apart, each box grown by ``MOVING_MARGIN``, so the whole
        path is covered (a path passing within that margin of a base is refused too)."""
        space = self.layouts
        for row in space.moving:
            motion, centre = space.motions[row], tuple(space.nominal[row, 0:3])
            n = max(8, math.ceil(motion.max_speed(centre) * motion.period / (2 * MOVING_MARGIN)))
            t = np.arange(n) * (motion.period / n)
            rows = space.at(t)
            rows[:, row, 3:6] += 2 * MOVING_MARGIN
            blocked = self._kernel.blocking_rows(rows.to(self.device))[:, row].cpu().numpy()
            if blocked.any():
                raise SceneError(
                    f"scene {self.name!r}: obstacle {space.names[row]!r}'s {motion.kind} motion meets a "
                    f"fixed box of an arm (its base) at t = {t[blocked.argmax()]:.4g} s (phase "
                    f"{space.phase_low[row]:.4g}); every configuration would collide then"
                )

    def layout_blocked(self, layout: Any) -> np.ndarray:
        """bool (B,): layouts whose randomised obstacles meet a fixed box of an arm (its base):
        in such a layout every configuration is in collision."""
        t = self._layouts_or_fail().as_tensor(layout, dtype=self.dtype, device=self.device)
        return self._kernel.layout_geometry(t).blocked.cpu().numpy()

    def with_obstacles(self, layout: Any) -> Scene:
        """A fixed scene (no randomised obstacles) with the boxes of one layout (K, 9): for the
        planners that build on one workcell (PRM, the reference), validation and rendering."""
        spec = self._layouts_or_fail().fixed_spec(self.spec, layout)
        return Scene(spec, self.device, self.dtype, self.chunk_size, self.use_compiled)

    def _rows_layout(self, obstacles: Any, batch: int, name: str = "obstacles") -> LayoutBoxes | None:
        """``obstacles`` (K, 9) or (batch, K, 9) as per-row boxes; None stays None (the nominal
        obstacles)."""
        if obstacles is None:
            return None
        t = self._layouts_or_fail().as_tensor(obstacles, name, self.dtype, self.device, batch)
        return self._kernel.layout_geometry(t)

    def joint_mask(self, obstacles: Any) -> torch.Tensor | None:
        """bool (B, dof): the joints that move in each row's cell, the others held still by the
        MDP; None: every joint (a scene's arms are all there; a family's template,
        :class:`~mammrl.scene.cells.CellScene`, says it per cell)."""
        return None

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
        c, r = self._kernel.world_boxes_t(q.T, lay)
        half = self.half_sizes if lay is None else self._kernel.half_rows(lay).permute(2, 0, 1)
        return c.expand(-1, -1, batch).permute(2, 0, 1), r.expand(-1, -1, -1, batch).permute(3, 0, 1, 2), half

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
        out = self._kernel.collide(q, lay=self._rows_layout(obstacles, q.shape[0]))
        return out if batched else out[0]

    def is_valid(self, q: Any, obstacles: Any = None) -> torch.Tensor:
        """bool (B,): within the limits and collision-free."""
        q, batched = self._q(q)
        if self._compiled_rows(q.shape[0]):
            out = torch.from_numpy(
                self.compiled.is_valid(q.double().numpy(), self._layout_array(obstacles, q))
            )
        else:
            out = self._kernel.valid(q, self._rows_layout(obstacles, q.shape[0]))
        return out if batched else out[0]

    def rest_valid(self, q: Any, obstacles: Any = None) -> torch.Tensor:
        """bool (B,): valid with every moving obstacle anywhere on its path (the other rows
        ``obstacles``'), so the arms can rest at ``q`` whenever they arrive: a start or a goal
        of a query among moving obstacles. The instants are at most ``2 * MOVING_MARGIN`` of
        travel apart, each box's half sizes grown by ``2 * MOVING_MARGIN``: wherever a timed
        check (:mod:`mammrl.scene.spacetime`) puts a box, within ``MOVING_MARGIN`` of one of
        these instants' positions, grown by up to ``MOVING_MARGIN``, it lies inside one of them,
        so standing at a rest pose is never refused (never a hit in the timed MDP)."""
        if not self.has_motion:
            raise ValueError(
                f"scene {self.name!r} has no moving obstacle: check its configurations with is_valid"
            )
        space = self.layouts
        q, batched = self._q(q)
        travel = max(
            2 * math.pi * space.motions[k].radius(tuple(space.nominal[k, 0:3])) for k in space.moving
        )
        n = max(8, math.ceil(travel / (2 * MOVING_MARGIN)))
        ok = torch.ones(q.shape[0], dtype=torch.bool, device=q.device)
        for u in np.arange(n) * (2 * math.pi / n):  # at t = 0 a row's phase is its angle
            rows = space.at(0.0, np.full(space.shape[0], u), obstacles)
            rows[:, space.moving, 3:6] += 4 * MOVING_MARGIN  # full sizes: half sizes + 2 margins
            ok &= self.is_valid(q, rows.to(self.dtype).to(self.device).expand(q.shape[0], -1, -1))
        return ok if batched else ok[0]

    def all_valid(self, q: Any, obstacles: Any = None) -> bool:
        """``bool(is_valid(q, obstacles).all())``, the one check of a planner's inputs: a few
        rows of a float64 array go to the compiled checker without tensors (each query pays
        this check), in the scene's precision as :meth:`is_valid` checks them."""
        if isinstance(q, np.ndarray) and q.ndim == 2 and self._compiled_rows(len(q)):
            with np.errstate(over="ignore"):  # beyond the dtype's range: outside the limits
                q = q.astype(NUMPY_DTYPES.get(self.dtype, np.float64)).astype(np.float64)
            if not np.isfinite(q).all():
                return False
            return bool(self.compiled.is_valid(q, self._layout_array(obstacles, q)).all())
        return bool(self.is_valid(q, obstacles).all())

    def _compiled_rows(self, n: int) -> bool:
        """Whether a point check of n configurations goes to the compiled checker (few rows on
        a CPU scene) rather than the batched kernel."""
        return self.use_compiled and n <= _COMPILED_BATCH

    def _layout_array(self, obstacles: Any, q: Any) -> np.ndarray | None:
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
        hit = self._kernel.all_pairs(q, lay)
        return [[self.pair_names[j] for j in torch.nonzero(row).flatten().tolist()] for row in hit.T]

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
        if self.use_compiled:
            lay = self._layout_array(obstacles, a)
            out = self.compiled.segment_valid(
                a.double().numpy(), b.double().numpy(), max_step, certified, lay
            )
            out = torch.from_numpy(out)
        else:
            check = certified_segments if certified else point_segments
            out = check(self._kernel, a, b, max_step, self._rows_layout(obstacles, a.shape[0]))
        return out if batched and batched_b else out[0]

    def sample_uniform(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """(n, dof) configurations uniform inside the joint limits."""
        u = torch.rand(n, self.dof, generator=generator, device=self.device, dtype=self.dtype)
        return self.joint_low + u * (self.joint_high - self.joint_low)

    def mjcf_model(self):
        """The scene as a dm_control ``mjcf.RootElement`` (see :mod:`mammrl.scene.mjcf`)."""
        from mammrl.scene.mjcf import build_mjcf

        return build_mjcf(self.spec)

    def collide_unchecked(self, q: torch.Tensor, obstacles: torch.Tensor | None = None) -> torch.Tensor:
        """``in_collision`` for callers that already hold a finite (B, dof) tensor of the scene's
        dtype and device with every row inside the joint limits (the environment's hot path),
        and, if any, checked (B, K, 9) layouts of the same dtype."""
        lay = None if obstacles is None else self._kernel.layout_geometry(obstacles)
        return self._kernel.collide(q, exact_outside_limits=False, lay=lay)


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
