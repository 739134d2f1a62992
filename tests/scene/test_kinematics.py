"""Forward kinematics against MuJoCo's body poses and against the reference's own formulas."""

import numpy as np
import pytest
import torch

from mammrl.scene import load_scene
from mammrl.scene.reference import MujocoChecker
from tests.conftest import SCENES


def _rz(q):
    c, s = np.cos(q), np.sin(q)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def _tr(x, y, z):
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


RX_M90 = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=float)


def reference_frames(q, y_base):
    """The paper's frame chain (docs/scene.md), written out: F0..F3 of one arm as 4x4 transforms."""
    f0 = _tr(0, y_base, 0.036) @ _rz(q[0])
    f1 = f0 @ _tr(0, 0, 0.0405) @ RX_M90 @ _rz(q[1])
    f2 = f1 @ _tr(0.128, 0.024, 0) @ _rz(q[2])
    f3 = f2 @ _tr(0.124, 0, 0)
    return [f0, f1, f2, f3]


def test_fk_matches_reference_formulas(dual_arm64):
    q = dual_arm64.sample_uniform(200, torch.Generator().manual_seed(0))
    frames = dual_arm64.frames(q)
    for arm, y_base in enumerate([0.0, 0.35]):
        pos, rot = frames[arm]
        for b in range(len(q)):
            ref = reference_frames(q[b, 3 * arm : 3 * arm + 3].numpy(), y_base)
            for k, t in enumerate(ref):
                np.testing.assert_allclose(pos[b, k].numpy(), t[:3, 3], atol=1e-12)
                np.testing.assert_allclose(rot[b, k].numpy(), t[:3, :3], atol=1e-12)


def test_boxes_follow_their_frames(dual_arm64):
    """Box centre = frame origin + frame rotation @ local centre (gripper in F3, link2 in F1)."""
    q = dual_arm64.sample_uniform(50, torch.Generator().manual_seed(1))
    centres, rots, half = dual_arm64.boxes(q)
    assert centres.shape == (50, 14, 3) and rots.shape == (50, 14, 3, 3) and half.shape == (14, 3)
    pos, rot = dual_arm64.frames(q)[1]  # arm2
    k = dual_arm64.box_names.index("arm2/gripper")
    expected = pos[:, 3] + (rot[:, 3] @ torch.tensor([0.073, -0.005, 0.0], dtype=torch.float64))
    torch.testing.assert_close(centres[:, k], expected)
    torch.testing.assert_close(rots[:, k], rot[:, 3])
    bar = dual_arm64.box_names.index("bar")
    torch.testing.assert_close(
        centres[:, bar], torch.tensor([0.25, 0.18, 0.5], dtype=torch.float64).expand(50, 3)
    )
    torch.testing.assert_close(half[bar], torch.tensor([0.025, 0.025, 0.5], dtype=torch.float64))


@pytest.mark.parametrize("name", SCENES)
def test_fk_matches_mujoco_body_poses(name):
    scene = load_scene(name, dtype=torch.float64)
    ref = MujocoChecker(scene.spec)
    # Inside the limits and well beyond them: kinematics does not care about limits.
    q = (
        torch.rand(300, scene.dof, generator=torch.Generator().manual_seed(2), dtype=torch.float64) * 2 - 1
    ) * 3.5
    frames = scene.frames(q)
    for arm_i, arm in enumerate(scene.spec.arms):
        pos, rot = frames[arm_i]
        for k, frame in enumerate(scene.spec.arm_types[arm.type].frames):
            mpos, mrot = ref.body_pose(q, f"{arm.name}_{frame.name}")
            np.testing.assert_allclose(pos[:, k].numpy(), mpos, atol=1e-6)
            np.testing.assert_allclose(rot[:, k].numpy(), mrot, atol=1e-6)


def test_float32_fk_close_to_float64():
    s32, s64 = load_scene("dual_arm"), load_scene("dual_arm", dtype=torch.float64)
    q = s64.sample_uniform(1000, torch.Generator().manual_seed(3))
    c32 = s32.boxes(q)[0].double()
    c64 = s64.boxes(q)[0]
    assert (c32 - c64).abs().max() < 1e-6


def _moved(spec, generator):
    """The spec with each base moved up to 5 cm and turned about z by up to 0.5 rad."""
    import dataclasses

    arms = []
    for arm in spec.arms:
        dx, dy, yaw = (torch.rand(3, generator=generator, dtype=torch.float64) * 2 - 1).tolist()
        c, s = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.asarray(arm.rot)
        pos = (arm.pos[0] + 0.05 * dx, arm.pos[1] + 0.05 * dy, arm.pos[2])
        arms.append(dataclasses.replace(arm, pos=pos, rot=tuple(map(tuple, rot))))
    return dataclasses.replace(spec, arms=tuple(arms))


def test_bases_given_per_configuration_are_the_cells_with_those_bases():
    """One scene's kinematics with each configuration's own base poses gives the frames and
    boxes that each cell with those bases, built on its own, gives."""
    from mammrl.scene.kinematics import Kinematics

    template = load_scene("triple_arm", dtype=torch.float64)
    g = torch.Generator().manual_seed(3)
    cells = [template.spec, _moved(template.spec, g), _moved(template.spec, g)]
    q = template.sample_uniform(30, g)
    cell = torch.arange(30) % 3  # each configuration in one of the cells
    rot = torch.tensor(np.array([[a.rot for a in c.arms] for c in cells]))[cell]  # (B, m, 3, 3)
    pos = torch.tensor(np.array([[a.pos for a in c.arms] for c in cells]))[cell]  # (B, m, 3)
    base = (rot.permute(1, 2, 3, 0), pos.permute(1, 2, 0))
    kin = template.kinematics
    centres, rots = kin.arm_boxes(q.T, base)
    frames = kin.frames(q, base)
    geometry = kin.moving_box_geometry(q.T, base)
    for i, spec in enumerate(cells):
        own, rows = Kinematics(spec, dtype=torch.float64), cell == i
        c, r = own.arm_boxes(q[rows].T)
        torch.testing.assert_close(centres[..., rows], c)
        torch.testing.assert_close(rots[..., rows], r)
        for (p, rr), (op, orr) in zip(frames, own.frames(q[rows]), strict=True):
            torch.testing.assert_close(p[rows], op)
            torch.testing.assert_close(rr[rows], orr)
        for mine, theirs in zip(geometry, own.moving_box_geometry(q[rows].T), strict=True):
            torch.testing.assert_close(mine[..., rows], theirs)
    moved = cell == 1  # the given bases matter: the template's own put those boxes elsewhere
    assert not torch.allclose(kin.arm_boxes(q[moved].T)[0], centres[..., moved])
