"""Segment checks on the torch kernel: ``Scene.segment_valid``'s two rules, batched.

Certified: points along each segment are checked with every moving box inflated by how far
any of its points can travel over the stretch of the segment around the point
(``mammrl.scene.bounds.lever_arms``), so a free point proves that stretch free, not just the
point itself; the intervals are halved breadth first, one batched check per halving. Points
alone: the evenly spaced points of each segment, grouped into batches of about
``chunk_size`` points.
"""

from __future__ import annotations

import torch

from mammrl.scene.tables import MAX_SWEEP_MARGIN, ROUNDING_MARGIN
from mammrl.scene.torch_kernel import LayoutBoxes, TorchKernel

__all__ = ["certified_segments", "point_segments"]


def certified_segments(
    kernel: TorchKernel, a: torch.Tensor, b: torch.Tensor, max_step: float, lay: LayoutBoxes | None = None
) -> torch.Tensor:
    """bool (S,): ``segment_valid``'s certified rule on segments a -> b (S, dof)."""
    length = torch.linalg.vector_norm(b - a, dim=-1)
    sweep = (b - a).abs() @ kernel.lever_moving.T  # (S, D): each box's travel over the segment
    low, high = kernel.joint_low, kernel.joint_high
    out = ((a > low) & (a < high) & (b > low) & (b < high)).all(-1)
    seg = torch.nonzero(out).flatten()  # the open intervals [t0, t1] of each segment
    t0 = torch.zeros(len(seg), dtype=kernel.dtype, device=kernel.device)
    t1 = torch.ones_like(t0)
    while seg.numel():
        width = t1 - t0
        margin = sweep[seg] * (width / 2).unsqueeze(-1) + ROUNDING_MARGIN
        check = margin.amax(-1) <= MAX_SWEEP_MARGIN
        free = torch.zeros_like(check)
        rows = torch.nonzero(check).flatten()
        if rows.numel():
            mid = torch.lerp(a[seg[rows]], b[seg[rows]], ((t0[rows] + t1[rows]) / 2).unsqueeze(-1))
            free[rows] = ~kernel.collide(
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


def point_segments(
    kernel: TorchKernel, a: torch.Tensor, b: torch.Tensor, max_step: float, lay: LayoutBoxes | None = None
) -> torch.Tensor:
    """bool (S,): ``segment_valid(certified=False)``: the evenly spaced points alone."""
    device, dtype = kernel.device, kernel.dtype
    n = torch.ceil(torch.linalg.vector_norm(b - a, dim=-1) / max_step).clamp_(min=1).long()
    counts = n + 1
    out = torch.ones(a.shape[0], dtype=torch.bool, device=device)
    # Group segments so that each group has about chunk_size points.
    ends = torch.cumsum(counts, 0)
    group = torch.div(ends - 1, kernel.chunk_size, rounding_mode="floor")
    bounds = torch.searchsorted(group, torch.arange(int(group[-1]) + 2, device=device)).tolist()
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=False):
        if lo == hi:
            continue
        c = counts[lo:hi]
        seg = torch.repeat_interleave(torch.arange(lo, hi, device=device), c)
        first = torch.cumsum(c, 0) - c
        local = torch.arange(int(c.sum()), device=device) - torch.repeat_interleave(first, c)
        t = (local.to(dtype) / n[seg].to(dtype)).unsqueeze(-1)
        ok = kernel.valid(torch.lerp(a[seg], b[seg], t), None if lay is None else lay.rows(seg))
        out[lo:hi] = (
            torch.zeros(hi - lo, dtype=torch.bool, device=device)
            .index_put_((seg[~ok] - lo,), torch.tensor(True, device=device))
            .logical_not_()
        )
    return out
