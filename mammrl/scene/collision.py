"""Batched oriented-box intersection: the 15-axis separating-axis test, batch-last.

The test is the classic OBB test (Gottschalk et al. 1996; Ericson, *Real-Time Collision
Detection*, §4.4.1): in A's frame, with ``R = AᵀB`` and ``t = Aᵀ(c_B - c_A)``, two boxes are
disjoint iff one of A's 3 face normals, B's 3 face normals or the 9 edge cross products
``A_i x B_j`` separates their projections. ``eps`` is added to ``|R|`` so that near-parallel
edges (a degenerate cross product) never produce a false separation.

Every tensor keeps its batch axis *last* (``(3, M)`` vectors, ``(3, 3, M)`` matrices whose
columns are box axes): each arithmetic op then runs over one long contiguous axis, which is
what makes the test fast on a CPU, and the code is branch-free, so it runs unchanged on CUDA.
"""

from __future__ import annotations

import torch

__all__ = ["obb_intersect"]

# Edge axis A_i x B_j, for i, j in 0..2, with i1 = i+1, i2 = i+2, j1 = j+1, j2 = j+2 (mod 3):
#   |t[i2] R[i1,j] - t[i1] R[i2,j]|  >  a[i1] |R[i2,j]| + a[i2] |R[i1,j]| + b[j1] |R[i,j2]| + b[j2] |R[i,j1]|
_I = [0, 0, 0, 1, 1, 1, 2, 2, 2]
_J = [0, 1, 2, 0, 1, 2, 0, 1, 2]
_I1 = [(i + 1) % 3 for i in _I]
_I2 = [(i + 2) % 3 for i in _I]
_J1 = [(j + 1) % 3 for j in _J]
_J2 = [(j + 2) % 3 for j in _J]
_I1J = [a * 3 + b for a, b in zip(_I1, _J, strict=True)]  # flat indices into a row-major 3x3
_I2J = [a * 3 + b for a, b in zip(_I2, _J, strict=True)]
_IJ1 = [a * 3 + b for a, b in zip(_I, _J1, strict=True)]
_IJ2 = [a * 3 + b for a, b in zip(_I, _J2, strict=True)]
_EDGE_INDEX = torch.tensor([_I1, _I2, _J1, _J2, _I1J, _I2J, _IJ1, _IJ2])
_edge_index_cache: dict[torch.device, tuple[torch.Tensor, ...]] = {}


def _edge_index(device: torch.device) -> tuple[torch.Tensor, ...]:
    if device not in _edge_index_cache:
        _edge_index_cache[device] = tuple(_EDGE_INDEX.to(device).unbind(0))
    return _edge_index_cache[device]


def obb_intersect(
    ca: torch.Tensor,
    ra: torch.Tensor,
    ha: torch.Tensor,
    cb: torch.Tensor,
    rb: torch.Tensor,
    hb: torch.Tensor,
    eps: float = 1e-6,
) -> torch.Tensor:
    """Separating-axis test for M box pairs, batch-last.

    Args:
        ca, cb: centres (3, M). ra, rb: rotations (3, 3, M), columns are the box axes.
        ha, hb: half sizes (3, M). eps: added to |R| against parallel edges.
    Returns:
        bool (M,): True where the boxes intersect (touching counts as intersecting).
    """
    r = (ra.unsqueeze(2) * rb.unsqueeze(1)).sum(0)  # (3, 3, M): R_ij = A_i . B_j
    t = (ra * (cb - ca).unsqueeze(1)).sum(0)  # (3, M): centre offset in A's frame
    abs_r = r.abs() + eps

    # A's face axes: |t_i| > a_i + sum_j b_j |R_ij|
    sep = (t.abs() > ha + (abs_r * hb.unsqueeze(0)).sum(1)).any(0)
    # B's face axes: |sum_i R_ij t_i| > sum_i a_i |R_ij| + b_j
    tb = (r * t.unsqueeze(1)).sum(0)
    sep |= (tb.abs() > (abs_r * ha.unsqueeze(1)).sum(0) + hb).any(0)
    # Edge axes.
    i1, i2, j1, j2, i1j, i2j, ij1, ij2 = _edge_index(r.device)
    rf, af = r.flatten(0, 1), abs_r.flatten(0, 1)  # (9, M)

    def take(x, idx):
        return x.index_select(0, idx)

    rad = take(ha, i1) * take(af, i2j) + take(ha, i2) * take(af, i1j)
    rad += take(hb, j1) * take(af, ij2) + take(hb, j2) * take(af, ij1)
    proj = take(t, i2) * take(rf, i1j) - take(t, i1) * take(rf, i2j)
    sep |= (proj.abs() > rad).any(0)
    return ~sep
