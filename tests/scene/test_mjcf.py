"""The MJCF model: the same checked pairs as the torch scene, and the joints' qpos addresses."""

import numpy as np
import pytest

from mammrl.scene import load_scene
from mammrl.scene.mjcf import build_mjcf, geom_name, qpos_addresses
from tests.conftest import SCENES


@pytest.mark.parametrize("name", SCENES)
def test_contact_pairs_are_the_scenes_checked_pairs(name):
    scene = load_scene(name)
    model = build_mjcf(scene.spec)
    mj = [(p.geom1.name, p.geom2.name) for p in model.contact.get_children("pair")]

    def mj_name(box: str) -> str:
        return geom_name(*box.split("/")) if "/" in box else box

    assert mj == [(mj_name(a), mj_name(b)) for a, b in scene.pair_names]


@pytest.mark.parametrize("name", SCENES)
def test_qpos_addresses_follow_the_scene_joint_order(name):
    from dm_control import mjcf

    scene = load_scene(name)
    physics = mjcf.Physics.from_mjcf_model(build_mjcf(scene.spec))
    adr = qpos_addresses(physics.model.ptr, scene.joint_names)
    expected = [physics.model.joint(n.replace("/", "_")).qposadr[0] for n in scene.joint_names]
    assert adr.tolist() == expected and adr.dtype == np.int64
    # Reversed names, reversed addresses: the order is the caller's, not the model's.
    assert qpos_addresses(physics.model.ptr, scene.joint_names[::-1]).tolist() == expected[::-1]


def test_qpos_addresses_unknown_joint():
    from dm_control import mjcf

    scene = load_scene("dual_arm")
    physics = mjcf.Physics.from_mjcf_model(build_mjcf(scene.spec))
    with pytest.raises(KeyError, match=r"no joint named 'arm3_F0' \(scene joint 'arm3/F0'\)"):
        qpos_addresses(physics.model.ptr, [*scene.joint_names, "arm3/F0"])
