"""The separating-axis test against an independent oracle (a linear program)."""

import numpy as np
import pytest
import torch
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from mammrl.scene.collision import obb_intersect


def _halfspaces(c, r, h):
    """A box as {x : A x <= b}."""
    a = np.concatenate([r.T, -r.T])
    b = np.concatenate([r.T @ c + h, -(r.T @ c) + h])
    return a, b


def lp_intersect(box_a, box_b, shrink=0.0):
    """Exact oracle: the boxes (each shrunk by ``shrink`` on every face) share a point."""
    a1, b1 = _halfspaces(*box_a)
    a2, b2 = _halfspaces(*box_b)
    res = linprog(
        np.zeros(3),
        A_ub=np.concatenate([a1, a2]),
        b_ub=np.concatenate([b1, b2]) - shrink,
        bounds=[(None, None)] * 3,
    )
    return res.status == 0


def _sat(box_a, box_b, eps=1e-6):
    def col(x):
        return torch.as_tensor(x, dtype=torch.float64)[..., None]

    return bool(
        obb_intersect(
            col(box_a[0]), col(box_a[1]), col(box_a[2]), col(box_b[0]), col(box_b[1]), col(box_b[2]), eps
        )[0]
    )


def test_sat_matches_linear_program_on_random_boxes():
    rng = np.random.default_rng(0)
    checked = agree = 0
    for _ in range(500):
        boxes = [
            (
                rng.uniform(-0.3, 0.3, 3),
                Rotation.random(random_state=rng).as_matrix(),
                rng.uniform(0.02, 0.2, 3),
            )
            for _ in range(2)
        ]
        grown = lp_intersect(*boxes, shrink=-1e-6)
        shrunk = lp_intersect(*boxes, shrink=1e-6)
        if grown != shrunk:  # within 1e-6 of touching: either answer is right
            continue
        checked += 1
        agree += _sat(*boxes) == grown
    assert checked > 450
    assert agree == checked


def _face_axes_separate(box_a, box_b):
    (ca, ra, ha), (cb, rb, hb) = box_a, box_b
    for axis in np.concatenate([ra.T, rb.T]):
        radius = np.abs(ra.T @ axis) @ ha + np.abs(rb.T @ axis) @ hb
        if abs(axis @ (cb - ca)) > radius:
            return True
    return False


def test_edge_edge_separation_is_detected():
    """Two boxes whose 6 face axes all overlap but an edge cross product separates them."""
    h = np.array([0.5, 0.5, 0.5])
    ra = Rotation.from_euler("z", 45, degrees=True).as_matrix()
    rb = Rotation.from_euler("x", 45, degrees=True).as_matrix()
    ca, cb = np.zeros(3), np.array([0.0, 0.0, 0.0])
    # Slide B along the edge-edge normal until the LP says they are apart.
    normal = np.cross(ra[:, 0], rb[:, 1])
    normal /= np.linalg.norm(normal)
    edge_only = 0
    for d in np.linspace(0.5, 2.0, 50):
        cb = d * normal
        box_a, box_b = (ca, ra, h), (cb, rb, h)
        truth = lp_intersect(box_a, box_b)
        if truth != lp_intersect(box_a, box_b, shrink=-1e-5):
            continue
        assert _sat(box_a, box_b) == truth
        edge_only += (not truth) and not _face_axes_separate(box_a, box_b)
    assert edge_only > 0, "no case was separated by an edge axis alone"


@pytest.mark.parametrize("gap,expected", [(1e-4, False), (-1e-4, True), (0.0, True)])
def test_face_contact(gap, expected):
    h = np.array([0.1, 0.1, 0.1])
    a = (np.zeros(3), np.eye(3), h)
    b = (np.array([0.2 + gap, 0.0, 0.0]), np.eye(3), h)
    assert _sat(a, b) is expected


def test_batch_and_dtype():
    rng = np.random.default_rng(1)
    m = 64
    c = torch.tensor(rng.uniform(-0.2, 0.2, (3, m)), dtype=torch.float32)
    r = torch.tensor(Rotation.random(m, random_state=rng).as_matrix().transpose(1, 2, 0), dtype=torch.float32)
    h = torch.full((3, m), 0.05)
    out = obb_intersect(c, r, h, torch.zeros(3, m), torch.eye(3)[..., None].expand(3, 3, m), h)
    assert out.shape == (m,) and out.dtype == torch.bool
    # each column alone gives the same answer
    for i in range(0, m, 9):
        alone = obb_intersect(
            c[:, i : i + 1], r[..., i : i + 1], h[:, :1], torch.zeros(3, 1), torch.eye(3)[..., None], h[:, :1]
        )
        assert alone.item() == out[i].item()
