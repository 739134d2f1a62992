"""The scene's tables, built once from its spec: which boxes exist and which pairs are checked.

:class:`SceneTables` holds the frame tree (:class:`~mammrl.scene.frames.FrameTree`), every box
(arm boxes arm-major, then obstacles) and the pair table that both checkers test: the torch
kernel (:mod:`mammrl.scene.torch_kernel`) and the compiled one (:mod:`mammrl.scene.compiled`).

The pair table starts from ``SceneSpec.checked_pairs``. Pairs that cannot touch for any q
inside the joint limits (their reachable AABBs, bounded by interval arithmetic,
:mod:`mammrl.scene.bounds`, are disjoint) are left out of the fast paths, and pairs of two
static boxes (bases, obstacles) are tested once, when the scene is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mammrl.scene.bounds import arm_box_aabbs, lever_arms
from mammrl.scene.frames import FrameTree
from mammrl.scene.layouts import LayoutSpace
from mammrl.scene.spec import SceneSpec

__all__ = ["BROAD_MARGIN", "MAX_SWEEP_MARGIN", "ROUNDING_MARGIN", "BoxInfo", "SceneTables"]

BROAD_MARGIN = 1e-5  # metres; keeps the broad phase conservative against the SAT's eps
#: metres: the most a certified segment check inflates a box by; an interval whose boxes would
#: need more is halved first (the pairs such a check tests are chosen for this margin)
MAX_SWEEP_MARGIN = 0.05
#: metres added to every certified inflation: covers the rounding of float32 kinematics
ROUNDING_MARGIN = 1e-6

Pair = tuple[int, int]


@dataclass(frozen=True)
class BoxInfo:
    name: str  # "arm1/link2" or an obstacle's name
    arm: int  # arm index, -1 for obstacles
    static: bool  # pose independent of q (arm bases before any joint, obstacles)


@dataclass(frozen=True, eq=False)
class SceneTables:
    """Boxes and pairs of a scene, as public box indices (pairs ``(a, b)``, ``a < b``).

    ``pairs``: every checked pair; ``static_pairs``: those of two static boxes (tested once,
    when the scene is built); ``live_pairs``: the others that some q inside the limits can
    bring into contact (the only ones the fast path tests); ``aabb_exact_pairs``: of those,
    the ones an AABB overlap already decides; ``certified_pairs``: what a certified segment
    check tests (its inflated boxes reach further); ``base_pairs``: a fixed arm box and a
    randomised obstacle (static within one layout: tested once per layout)."""

    frames: FrameTree
    box_info: list[BoxInfo]
    half: np.ndarray  # (K, 3) float64 half sizes of every box
    obstacle_centre: np.ndarray  # (O, 3) the obstacles' world centres (their nominal ones)
    obstacle_rot: np.ndarray  # (O, 3, 3) and rotations
    num_arm_boxes: int
    layouts: LayoutSpace | None
    layout_boxes: list[int]  # public indices of the randomised obstacles, in layout order
    lever_arms: np.ndarray  # (K_arm, dof): mammrl.scene.bounds.lever_arms
    pairs: list[Pair]
    static_pairs: list[Pair]
    live_pairs: list[Pair]
    aabb_exact_pairs: list[Pair]
    certified_pairs: list[Pair]
    base_pairs: list[Pair]

    @classmethod
    def from_spec(cls, spec: SceneSpec) -> SceneTables:
        frames = FrameTree.from_spec(spec)
        arm_boxes = [(ai, arm, b) for ai, arm in enumerate(spec.arms) for b in spec.arm_types[arm.type].boxes]
        box_info = [
            BoxInfo(f"{arm.name}/{b.name}", ai, bool(static))
            for (ai, arm, b), static in zip(arm_boxes, frames.box_static, strict=True)
        ]
        box_info += [BoxInfo(o.name, -1, True) for o in spec.obstacles]
        obstacle_half = [np.asarray(o.size) / 2 for o in spec.obstacles]
        num_arm_boxes = spec.box_offsets()[-1]
        layouts = LayoutSpace(spec) if spec.randomised else None
        layout_boxes = [num_arm_boxes + i for i in spec.randomised]
        pairs = spec.checked_pairs()
        lo, hi = _reachable_aabbs(spec, layouts)
        hull = [l.min(0) for l in lo], [h.max(0) for h in hi]  # each box's whole reach

        def live(margin: float) -> list[Pair]:
            return [
                (a, b)
                for a, b in pairs
                if not (box_info[a].static and box_info[b].static)
                and _can_touch(box_info, a, b, (lo, hi), hull, margin)
            ]

        live_pairs = live(BROAD_MARGIN)
        return cls(
            frames=frames,
            box_info=box_info,
            half=np.concatenate([frames.box_half, np.array(obstacle_half).reshape(-1, 3)]),
            obstacle_centre=np.array([o.center for o in spec.obstacles], dtype=np.float64).reshape(-1, 3),
            obstacle_rot=np.array([o.rot for o in spec.obstacles], dtype=np.float64).reshape(-1, 3, 3),
            num_arm_boxes=num_arm_boxes,
            layouts=layouts,
            layout_boxes=layout_boxes,
            lever_arms=lever_arms(spec),
            pairs=pairs,
            static_pairs=[(a, b) for a, b in pairs if box_info[a].static and box_info[b].static],
            live_pairs=live_pairs,
            aabb_exact_pairs=[
                (a, b) for a, b in live_pairs if _aabb_is_exact(spec, box_info, num_arm_boxes, a, b, lo, hi)
            ],
            # Certified checks inflate each box by up to MAX_SWEEP_MARGIN, which grows its AABB
            # by up to sqrt(3) times that: pairs that close can then touch too.
            certified_pairs=live(2 * math.sqrt(3) * MAX_SWEEP_MARGIN),
            base_pairs=[(a, b) for a, b in pairs if b in layout_boxes and box_info[a].static],
        )


AABBs = tuple[list[np.ndarray], list[np.ndarray]]  # per box, its (S, 3) or (3,) lo and hi


def _reachable_aabbs(spec: SceneSpec, layouts: LayoutSpace | None) -> AABBs:
    """Per box, conservative world AABBs over the joint range: (S, 3) lo and hi, one row per
    sub-box of its arm's joint space (see :mod:`mammrl.scene.bounds`); one row for obstacles."""
    lo, hi = [], []
    for ai, arm in enumerate(spec.arms):
        n = spec.arm_types[arm.type].dof
        splits = max(2, round(4096 ** (1 / n)))
        l, h = arm_box_aabbs(spec, ai, splits)
        lo += list(l.transpose(1, 0, 2))
        hi += list(h.transpose(1, 0, 2))
    reach = layouts.reach() if layouts is not None else None
    for i, o in enumerate(spec.obstacles):
        if i in spec.randomised:  # every box the distribution (or the motion) can put there
            row = spec.randomised.index(i)
            lo.append(reach[0][row][None])
            hi.append(reach[1][row][None])
            continue
        ext = np.abs(np.asarray(o.rot)) @ (np.asarray(o.size) / 2)
        lo.append((np.asarray(o.center) - ext)[None])
        hi.append((np.asarray(o.center) + ext)[None])
    return lo, hi


def _can_touch(box_info: list[BoxInfo], a: int, b: int, sub: AABBs, hull: AABBs, margin: float) -> bool:
    """False only if boxes a and b are more than ``margin`` apart (per axis) for every q
    inside the limits. Boxes of one arm are compared sub-box by sub-box (``sub``: same
    joints), others by their reachable hulls (``hull``)."""
    lo, hi = sub if box_info[a].arm == box_info[b].arm >= 0 else hull
    la, ha, lb, hb = lo[a], hi[a], lo[b], hi[b]
    overlap = ((la <= hb + margin) & (lb <= ha + margin)).all(-1)
    return bool(np.any(overlap))


def _aabb_is_exact(
    spec: SceneSpec,
    box_info: list[BoxInfo],
    num_arm_boxes: int,
    a: int,
    b: int,
    lo: list[np.ndarray],
    hi: list[np.ndarray],
) -> bool:
    """True if box a meets obstacle b exactly when their world AABBs overlap: b is
    world-aligned and, on two axes, contains everything a can reach. Then a's AABB
    overlapping b on the third axis means a point of a (convex, so its projection on
    that axis is its AABB's interval) lies at a height inside b and above b's footprint."""
    if box_info[b].arm != -1 or box_info[a].static:
        return False
    obstacle = spec.obstacles[b - num_arm_boxes]
    if b - num_arm_boxes in spec.randomised or not np.allclose(obstacle.rot, np.eye(3)):
        return False  # a drawn or moving box: its reach is not the box
    reach_lo, reach_hi = lo[a].min(0), hi[a].max(0)
    inside = (reach_lo >= lo[b][0]) & (reach_hi <= hi[b][0])
    return int(inside.sum()) >= 2
