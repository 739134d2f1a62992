"""The batched torch collision kernel of a :class:`~mammrl.scene.Scene`, on CPU or CUDA.

Data flow of a collision query on a batch of configurations ``q`` (B, dof):
forward kinematics -> world boxes (K, B) -> per checked pair, an AABB broad phase ->
the 15-axis separating-axis test on the surviving (configuration, pair) entries only.
The pairs come from the scene's :class:`~mammrl.scene.tables.SceneTables`: the live pairs
(those that some q inside the limits can bring into contact) on the fast path, and every
checked pair for configurations outside the limits, which are rare (the MDP rejects them
first), so that ``in_collision`` is exact everywhere.

Every tensor keeps its batch axis last. The kernel numbers boxes its own way: the moving
boxes in the kinematics' hot-path order, then the static ones (bases, obstacles), whose
geometry it computes once.

A batch may also give each configuration its own arm bases (:class:`LayoutBoxes` ``base``:
a batch of cells of one family, :mod:`mammrl.scene.workcells`). The scene's pair culling
holds for its own bases only, so such a batch tests every pair with a moving box, each by
the SAT, and each row's bases against the static boxes once (``blocked``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from mammrl.scene.collision import obb_intersect
from mammrl.scene.kinematics import Base, Kinematics
from mammrl.scene.layouts import LayoutSpace
from mammrl.scene.spec import SceneError, SceneSpec
from mammrl.scene.tables import BROAD_MARGIN, Pair, SceneTables

__all__ = ["KernelPairs", "LayoutBoxes", "TorchKernel"]


@dataclass(frozen=True)
class KernelPairs:
    """The kernel's pair lists (kernel box order, the moving box first): pairs the SAT
    decides (sat_a, sat_b), and pairs an AABB overlap already decides (aabb_a, aabb_b)."""

    sat_a: torch.Tensor
    sat_b: torch.Tensor
    aabb_a: torch.Tensor
    aabb_b: torch.Tensor


@dataclass(frozen=True)
class LayoutBoxes:
    """Per-row boxes of the randomised obstacles, batch-last: centres (R, 3, B), rotations
    (R, 3, 3, B), half sizes (R, 3, B), world AABB half extents (R, 3, B); and bool (B,): the
    rows whose static boxes meet (a layout's obstacle on a base: then every configuration
    collides). With ``base`` (each row's arm bases, :data:`~mammrl.scene.kinematics.Base`),
    also the world centres (S_b, 3, B), rotations (S_b, 3, 3, B) and AABB half extents of the
    arms' fixed boxes (``TorchKernel.base_boxes`` order)."""

    centre: torch.Tensor
    rot: torch.Tensor
    half: torch.Tensor
    ext: torch.Tensor
    blocked: torch.Tensor
    base: Base | None = None
    base_centre: torch.Tensor | None = None
    base_rot: torch.Tensor | None = None
    base_ext: torch.Tensor | None = None

    def rows(self, i: slice | torch.Tensor) -> LayoutBoxes:
        def pick(x):
            return None if x is None else x[..., i]

        base = None if self.base is None else (self.base[0][..., i], self.base[1][..., i])
        return LayoutBoxes(
            self.centre[..., i], self.rot[..., i], self.half[..., i], self.ext[..., i], self.blocked[i],
            base, pick(self.base_centre), pick(self.base_rot), pick(self.base_ext),
        )  # fmt: skip


class TorchKernel:
    """Box poses and collision tests of one scene, batched, in the scene's dtype and device."""

    def __init__(
        self,
        spec: SceneSpec,
        tables: SceneTables,
        device: torch.device,
        dtype: torch.dtype,
        chunk_size: int,
    ):
        self.tables, self.device, self.dtype, self.chunk_size = tables, device, dtype, chunk_size
        self.kinematics = Kinematics(spec, device, dtype, tables.frames)
        self.dof, self.eps = self.kinematics.dof, spec.sat_eps
        _, low, high = zip(*spec.joints(), strict=True)
        self.joint_low = torch.tensor(low, dtype=dtype, device=device)
        self.joint_high = torch.tensor(high, dtype=dtype, device=device)
        self.half_sizes = torch.tensor(tables.half, dtype=dtype, device=device)  # (K, 3)
        self._half_t = self.half_sizes.T.contiguous()  # (3, K)
        self._obstacle_centres = torch.tensor(tables.obstacle_centre[..., None], dtype=dtype, device=device)
        self._obstacle_rots = torch.tensor(tables.obstacle_rot[..., None], dtype=dtype, device=device)
        self._all_a = [a for a, _ in tables.pairs]
        self._all_b = [b for _, b in tables.pairs]
        self._init_hot_path(spec.box_offsets())
        self.exact = self._pair_lists(tables.live_pairs)
        self.certified = self._pair_lists(tables.certified_pairs, aabb_decided=False)
        # bases per row: every pair with a moving box, by the SAT (the culling assumed the bases)
        static = set(tables.static_pairs)
        self.every = self._pair_lists([p for p in tables.pairs if p not in static], aabb_decided=False)
        #: (K_arm, dof): metres per radian a point of each arm box can travel (bounds.lever_arms)
        self.lever_arms = torch.tensor(tables.lever_arms, dtype=dtype, device=device)
        self.lever_moving = self.lever_arms[self._moving].contiguous()  # (D, dof), kernel order

    def _init_hot_path(self, first: list[int]) -> None:
        """The kernel's box order: the moving boxes (in the kinematics' hot-path order), then
        the static ones (bases, obstacles), whose geometry is computed once here."""
        info, layout_boxes = self.tables.box_info, self.tables.layout_boxes
        moving = [first[arm] + k for arm, k in self.kinematics.moving_boxes]
        assert all(not info[i].static for i in moving)
        static = [i for i in range(len(info)) if i not in set(moving)]
        order = moving + static
        self._moving, self.num_moving = moving, len(moving)
        self.order = order  #: per kernel box, its public box index
        self._internal = {public: internal for internal, public in enumerate(order)}
        order_t = torch.tensor(order, dtype=torch.long, device=self.device)
        self.half_internal = self.half_sizes[order_t].T.contiguous()  # (3, K)
        centres, rots = self.world_boxes_t(torch.zeros(self.dof, 1, dtype=self.dtype, device=self.device))
        s = order_t[len(moving) :]
        sc, sr = centres[s, :, 0], rots[s, :, :, 0]  # (S, 3), (S, 3, 3)
        self._static_centre = sc.unsqueeze(-1)  # (S, 3, 1)
        self._static_ext = (sr.abs() * self.half_sizes[s].unsqueeze(-2)).sum(-1).unsqueeze(-1)
        self.static_rot = sr.permute(1, 2, 0).contiguous()  # (3, 3, S)
        frame = self.kinematics.moving_box_frame
        self.box_frame = torch.cat((frame, torch.zeros(len(static), dtype=torch.long, device=self.device)))
        # the randomised obstacles: their places among the static boxes, and per kernel box its
        # layout row (-1: not randomised)
        self._lay_static, self.lay_row = self._rows_of(layout_boxes)
        # pairs of a fixed arm box (a base) and a randomised obstacle: static for a layout, so
        # no kernel tests them; each layout is tested once (LayoutBoxes.blocked)
        base_pairs = self.tables.base_pairs
        fixed = torch.tensor([a for a, _ in base_pairs], dtype=torch.long, device=self.device)
        self._base_boxes = (
            centres[fixed, :, 0],
            rots[fixed, :, :, 0],
            self.half_sizes[fixed],
        )  # (P, 3), (P, 3, 3), (P, 3)
        self._base_rows = torch.tensor(
            [layout_boxes.index(b) for _, b in base_pairs], dtype=torch.long, device=self.device
        )
        # the arms' fixed boxes (bases), which a row's own bases move: per box its arm, its
        # centre in the base frame, its place among the static boxes, and per kernel box its row
        arm_static = [b for b in static if info[b].arm >= 0]
        self.base_boxes = arm_static  #: public indices of the arms' fixed boxes
        arm_t = torch.tensor([info[b].arm for b in arm_static], dtype=torch.long, device=self.device)
        rot0 = self.kinematics_base()
        local = [rot0[0][info[b].arm].T @ (centres[b, :, 0] - rot0[1][info[b].arm]) for b in arm_static]
        self._base_box_arm = arm_t
        self._base_box_local = torch.stack(local) if local else torch.zeros(0, 3, dtype=self.dtype)
        self._base_box_static, self.base_row = self._rows_of(arm_static)
        # static pairs that hold a fixed arm box: within a row of its own bases, tested per row
        self._cell_static = [(a, b) for a, b in self.tables.static_pairs if a in set(arm_static)]

    def _rows_of(self, boxes: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
        """For static boxes (public indices) that a row gives its own of: their places among
        the static boxes, and per kernel box its row among them (-1: not one of them)."""
        places = [self._internal[b] - self.num_moving for b in boxes]
        row = torch.full((len(self.order),), -1, dtype=torch.long, device=self.device)
        for i, b in enumerate(boxes):
            row[self._internal[b]] = i
        return torch.tensor(places, dtype=torch.long, device=self.device), row

    def kinematics_base(self) -> Base:
        """The scene's own base poses, unbatched: rotations (m, 3, 3) and positions (m, 3)."""
        m = self.kinematics.num_arms
        rot = torch.zeros(m, 3, 3, dtype=self.dtype, device=self.device)
        pos = torch.zeros(m, 3, dtype=self.dtype, device=self.device)
        for g in self.kinematics.groups:
            rot[g.arm_index], pos[g.arm_index] = g.base_rot, g.base_pos
        return rot, pos

    def _pair_lists(self, live: list[Pair], aabb_decided: bool = True) -> KernelPairs:
        """The kernel's pair lists; ``aabb_decided=False`` leaves every pair to the SAT (an
        inflated box can reach past the footprint that made an AABB overlap decisive)."""

        def index(pairs, k):
            return torch.tensor([p[k] for p in pairs], dtype=torch.long, device=self.device)

        decided = self.tables.aabb_exact_pairs if aabb_decided else []
        aabb = self._internal_pairs([p for p in live if p in decided])
        sat = self._internal_pairs([p for p in live if p not in decided])
        return KernelPairs(index(sat, 0), index(sat, 1), index(aabb, 0), index(aabb, 1))

    def _internal_pairs(self, pairs: list[Pair]) -> list[Pair]:
        """Public box pairs in the kernel's order, the moving box first."""
        out = []
        for a, b in pairs:
            ia, ib = self._internal[a], self._internal[b]
            out.append((ia, ib) if ia < self.num_moving else (ib, ia))
        return out

    def check_static_pairs(self, scene_name: str, pair_names: list[tuple[str, str]]) -> None:
        """Raise a ``SceneError`` naming the static box pairs that intersect (for every q)."""
        static = self.tables.static_pairs
        if not static:
            return
        zero = torch.zeros(self.dof, 1, dtype=self.dtype, device=self.device)
        hit = self.pair_test(*self.world_boxes_t(zero), [a for a, _ in static], [b for _, b in static])
        if bool(hit.any()):
            pairs = self.tables.pairs
            bad = [pair_names[pairs.index(static[i])] for i in torch.nonzero(hit[:, 0]).flatten()]
            raise SceneError(
                f"scene {scene_name!r} is in collision for every q: static boxes {bad} intersect"
            )

    # ------------------------------------------------------------------ boxes

    def world_boxes_t(
        self, qt: torch.Tensor, lay: LayoutBoxes | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Batch-last world boxes for qt (dof, B): centres (K, 3, B), rotations (K, 3, 3, B)."""
        centres, rots = self.kinematics.arm_boxes(qt, None if lay is None else lay.base)
        if len(self._obstacle_centres):
            batch = qt.shape[1]
            centres = torch.cat((centres, self._obstacle_centres.expand(-1, -1, batch)))
            rots = torch.cat((rots, self._obstacle_rots.expand(-1, -1, -1, batch)))
            if lay is not None:
                centres[self.tables.layout_boxes] = lay.centre
                rots[self.tables.layout_boxes] = lay.rot
        return centres, rots

    def layout_geometry(self, layout: torch.Tensor | None, base: Base | None = None) -> LayoutBoxes:
        """Checked layouts (B, R, 9) as per-row boxes, each tested against the arms' fixed boxes;
        with ``base`` (rotations (m, 3, 3, B), positions (m, 3, B)) each row's arms stand on
        their own bases (``layout`` None: the scene's obstacles, no randomised ones)."""
        if layout is None:
            batch = base[1].shape[-1]
            layout = torch.zeros(batch, 0, 9, dtype=self.dtype, device=self.device)
        centre, rot, half = LayoutSpace.boxes(layout.to(self.dtype))  # (B, R, ...)
        ext = (rot.abs() * half.unsqueeze(-2)).sum(-1)
        lay = LayoutBoxes(
            centre.permute(1, 2, 0),
            rot.permute(1, 2, 3, 0),
            half.permute(1, 2, 0),
            ext.permute(1, 2, 0),
            torch.zeros(len(layout), dtype=torch.bool, device=self.device),
        )
        if base is None:
            lay.blocked[:] = self._base_hits(centre, rot, half).any(-1)
            return lay
        base = (base[0].to(self.dtype), base[1].to(self.dtype))
        brot, bpos = base[0][self._base_box_arm], base[1][self._base_box_arm]
        bcentre = bpos + (brot * self._base_box_local[:, None, :, None]).sum(2)  # (S_b, 3, B)
        bhalf = self.half_sizes[self.base_boxes][..., None]
        bext = (brot.abs() * bhalf.unsqueeze(1)).sum(2)
        lay = LayoutBoxes(
            lay.centre, lay.rot, lay.half, lay.ext, lay.blocked, base, bcentre, brot, bext,
        )  # fmt: skip
        lay.blocked[:] = self._cell_blocked(lay)
        return lay

    def _static_rows(self, lay: LayoutBoxes) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Each row's static boxes, kernel static order: centres (S, 3, B), rotations
        (S, 3, 3, B), half sizes (S, 3, B), with the row's layout and its bases."""
        batch, n = lay.blocked.shape[0], len(self.order) - self.num_moving
        statics = torch.tensor(self.order[self.num_moving :], dtype=torch.long, device=self.device)
        c = self._static_centre.expand(-1, -1, batch).clone()
        r = self.static_rot.permute(2, 0, 1)[..., None].expand(-1, -1, -1, batch).clone()
        h = self.half_sizes[statics][..., None].expand(-1, -1, batch).clone()
        c[self._lay_static], r[self._lay_static], h[self._lay_static] = lay.centre, lay.rot, lay.half
        if lay.base is not None:
            c[self._base_box_static], r[self._base_box_static] = lay.base_centre, lay.base_rot
        assert c.shape[0] == n
        return c, r, h

    def _cell_blocked(self, lay: LayoutBoxes) -> torch.Tensor:
        """bool (B,): rows where a fixed arm box, on the row's bases, meets another static box."""
        batch, pairs = lay.blocked.shape[0], self._cell_static
        if not pairs or not batch:
            return torch.zeros(batch, dtype=torch.bool, device=self.device)
        c, r, h = self._static_rows(lay)
        moving = self.num_moving
        ia = torch.tensor([self._internal[a] - moving for a, _ in pairs], device=self.device)
        ib = torch.tensor([self._internal[b] - moving for _, b in pairs], device=self.device)

        def flat(x, i):  # (S, ..., B) rows i -> (..., P * B)
            return x[i].movedim(0, -2).flatten(-2)

        hit = obb_intersect(
            flat(c, ia), flat(r, ia), flat(h, ia), flat(c, ib), flat(r, ib), flat(h, ib), self.eps
        ).reshape(len(pairs), batch)
        return hit.any(0)

    def blocking_rows(self, layout: torch.Tensor) -> torch.Tensor:
        """bool (B, R): each row of checked layouts (B, R, 9) meets a fixed box of an arm."""
        return self._base_hits(*LayoutSpace.boxes(layout.to(self.dtype)))

    def _base_hits(self, centre: torch.Tensor, rot: torch.Tensor, half: torch.Tensor) -> torch.Tensor:
        """bool (B, R): the layout boxes (B, R, ...) that meet a fixed arm box."""
        batch, rows, pairs = centre.shape[0], centre.shape[1], len(self._base_rows)
        out = torch.zeros(batch, rows, dtype=torch.bool, device=self.device)
        if pairs and batch:  # each fixed arm box against its randomised obstacle, every row
            fc, fr, fh = self._base_boxes
            r = self._base_rows

            def flat(x):  # (P, B, ...) -> batch-last (..., P * B)
                return x.reshape(pairs * batch, *x.shape[2:]).movedim(0, -1)

            hit = obb_intersect(
                flat(fc[:, None].expand(-1, batch, -1)), flat(fr[:, None].expand(-1, batch, -1, -1)),
                flat(fh[:, None].expand(-1, batch, -1)), flat(centre[:, r].transpose(0, 1)),
                flat(rot[:, r].transpose(0, 1)), flat(half[:, r].transpose(0, 1)), self.eps,
            ).reshape(pairs, batch)  # fmt: skip
            owner = torch.nn.functional.one_hot(r, rows).T.to(self.dtype)  # (R, P): the pair's row
            out = (owner @ hit.to(self.dtype)).T > 0
        return out

    def half_rows(self, lay: LayoutBoxes | None) -> torch.Tensor | None:
        """(K, 3, B) half sizes of every box with the layout's, or None without a layout."""
        if lay is None:
            return None
        half = self.half_sizes.unsqueeze(-1).expand(-1, -1, lay.half.shape[-1]).clone()
        half[self.tables.layout_boxes] = lay.half
        return half

    # ------------------------------------------------------------------ tests

    def pair_test(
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

    def all_pairs(self, q: torch.Tensor, lay: LayoutBoxes | None = None) -> torch.Tensor:
        """bool (P, B): every checked pair (no culling) tested on configurations q (B, dof)."""
        centres, rots = self.world_boxes_t(q.T, lay)
        return self.pair_test(centres, rots, self._all_a, self._all_b, self.half_rows(lay))

    def valid(self, q: torch.Tensor, lay: LayoutBoxes | None = None) -> torch.Tensor:
        """bool (B,): strictly inside the limits and free."""
        inside = ((q > self.joint_low) & (q < self.joint_high)).all(-1)
        # rows outside the limits are invalid anyway: no exact path for them
        return inside & ~self.collide(q, exact_outside_limits=False, lay=lay)

    def collide(
        self,
        q: torch.Tensor,
        exact_outside_limits: bool = True,
        margin: torch.Tensor | None = None,
        lay: LayoutBoxes | None = None,
    ) -> torch.Tensor:
        """bool (B,): a checked pair intersects, in chunks of ``chunk_size`` configurations;
        ``margin`` (D, B) inflates the moving boxes (certified checks, certified pairs)."""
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
                out[r] = self.all_pairs(q[r], None if lay is None else lay.rows(r)).any(0)
        return out

    def _broad(
        self, qt: torch.Tensor, pairs: KernelPairs, margin: torch.Tensor | None, lay: LayoutBoxes | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Boxes (batch-last, kernel order) and the broad phase. Returns centres (K, 3, B),
        the moving frames' rotations (F, 3, 3, B), bool (P_sat, B): where the world AABBs of
        a SAT pair overlap (a necessary condition), and bool (B,): configurations decided
        as colliding by an AABB-decided pair. ``margin`` (D, B) inflates the moving boxes."""
        centre, ext, frame_rot = self.kinematics.moving_box_geometry(qt, None if lay is None else lay.base)
        if margin is not None:  # the AABB of a box inflated by m grows by m * |R| 1
            row_sums = frame_rot.abs().sum(2)[self.box_frame[: self.num_moving]]  # (D, 3, B)
            ext = ext + margin.unsqueeze(1) * row_sums
        batch = qt.shape[1]
        sc, se = self._static_centre.expand(-1, -1, batch), self._static_ext.expand(-1, -1, batch)
        if lay is not None:  # each row's own randomised obstacles
            sc, se = sc.clone(), se.clone()
            sc[self._lay_static], se[self._lay_static] = lay.centre, lay.ext
            if lay.base is not None:
                sc[self._base_box_static], se[self._base_box_static] = lay.base_centre, lay.base_ext
        c = torch.cat((centre, sc))
        e = torch.cat((ext, se))
        lo, hi = c - e, c + e
        decided = _overlap(lo, hi, pairs.aabb_a, pairs.aabb_b).any(0)
        near = _overlap(lo - BROAD_MARGIN, hi, pairs.sat_a, pairs.sat_b)
        return c, frame_rot, near, decided

    def _collide_chunk(
        self, qt: torch.Tensor, margin: torch.Tensor | None = None, lay: LayoutBoxes | None = None
    ) -> torch.Tensor:
        pairs = self.exact if margin is None else self.certified
        if lay is not None and lay.base is not None:
            pairs = self.every
        c, frame_rot, near, out = self._broad(qt, pairs, margin, lay)
        if lay is not None:
            out = out | lay.blocked
        near &= ~out  # configurations already known to collide need no SAT
        pair, cfg = torch.nonzero(near, as_tuple=True)
        if pair.numel():
            moving = self.num_moving
            ia, ib = pairs.sat_a[pair], pairs.sat_b[pair]  # ia is always a moving box
            ct, rt = c.transpose(0, 1), frame_rot.permute(1, 2, 0, 3)  # (3, K, B), (3, 3, F, B)
            rb = rt[:, :, self.box_frame[ib], cfg]
            static_b = ib >= moving
            if bool(static_b.any()):
                rb = torch.where(static_b, self.static_rot[:, :, (ib - moving).clamp(min=0)], rb)
            ha, hb = self.half_internal[:, ia], self.half_internal[:, ib]
            if lay is not None:  # pairs with a randomised obstacle: the row's box
                row = self.lay_row[ib]
                mine = torch.nonzero(row >= 0).flatten()
                if mine.numel():
                    rb, hb = rb.clone(), hb.clone()
                    rb[:, :, mine] = lay.rot[row[mine], :, :, cfg[mine]].permute(1, 2, 0)
                    hb[:, mine] = lay.half[row[mine], :, cfg[mine]].T
            if lay is not None and lay.base is not None:  # pairs with a base: the row's
                row = self.base_row[ib]
                mine = torch.nonzero(row >= 0).flatten()
                if mine.numel():
                    rb = rb.clone()
                    rb[:, :, mine] = lay.base_rot[row[mine], :, :, cfg[mine]].permute(1, 2, 0)
            if margin is not None:
                ha = ha + margin[ia, cfg]
                hb = hb + torch.where(static_b, 0.0, margin[ib.clamp(max=moving - 1), cfg])
            hit = obb_intersect(
                ct[:, ia, cfg], rt[:, :, self.box_frame[ia], cfg], ha,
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
