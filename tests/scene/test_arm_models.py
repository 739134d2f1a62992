"""The industrial arm types (conf/arm_type/ur5e.yaml, panda.yaml) against their published
collision models in MuJoCo (tests/data/menagerie): the frames follow the published
kinematics, every collision geom lies inside a box of its link, and no configuration that
MuJoCo finds in contact is free for the boxes (they are conservative)."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from mammrl.scene import load_scene
from mammrl.scene.spec import load_scene_config, parse_scene_spec
from tests.conftest import REPORT

mujoco = pytest.importorskip("mujoco")

DATA = Path(__file__).resolve().parents[1] / "data"


@dataclass(frozen=True)
class Model:
    xml: Path
    fingers: tuple[str, ...] = ()  # slide joints, set to a random opening in finger_range
    finger_range: tuple[float, float] = (0.0, 0.0)
    #: link pairs (i < j) MoveIt's collision matrix marks "Never" in collision (sampled on the
    #: mesh model; the stand-in capsules of some of them overlap): not compared
    never: frozenset = frozenset()


MODELS = {
    "ur5e": Model(DATA / "menagerie" / "ur5e_collision.xml"),
    "panda": Model(
        DATA / "menagerie" / "panda_collision.xml",
        fingers=("finger_joint1", "finger_joint2"),
        finger_range=(0.0, 0.04),
        never=frozenset(
            {(0, 2), (0, 3), (0, 4), (1, 3), (1, 4), (2, 4), (2, 6), (3, 5), (3, 6), (3, 7), (4, 6), (4, 7)}
        ),
    ),
}


def collision_model(xml: Path):
    """The MuJoCo model with every geom able to collide with every other, parent filtering off."""
    spec = mujoco.MjSpec.from_file(str(xml))
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 1, 1
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
    return spec.compile()


def link_of_body(model) -> np.ndarray:
    """Per body, its link: the number of hinge joints between the world and it."""
    link = np.zeros(model.nbody, dtype=int)
    for b in range(1, model.nbody):
        adr = range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b])
        link[b] = link[model.body_parentid[b]] + sum(
            model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE for j in adr
        )
    return link


def hinge_addresses(model) -> list[int]:
    """qpos addresses of the model's hinge joints, in the model's order."""
    return [
        model.jnt_qposadr[j] for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
    ]


def self_contact(link: np.ndarray, b1: int, b2: int, never: frozenset) -> bool:
    """A contact between bodies b1 and b2 of one arm counts: their links are two or more joints
    apart and not a pair MoveIt marks "Never"."""
    a, b = sorted((int(link[b1]), int(link[b2])))
    return b - a >= 2 and (a, b) not in never


def quat_of(rot) -> np.ndarray:
    """MuJoCo's quaternion of a 3x3 rotation (rows)."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(rot, dtype=float).reshape(-1))
    return quat


def half_extents(model, g: int, rot: np.ndarray) -> np.ndarray:
    """Half extents of geom g's exact enclosing box along a frame's axes (``rot``: the geom's
    rotation in that frame): a capsule or cylinder of radius r and half-length h along axis a
    spans h|a_i| + r (capsule) or h|a_i| + r sqrt(1 - a_i^2) (cylinder) along axis i."""
    size, kind = model.geom_size[g], model.geom_type[g]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return np.abs(rot) @ size
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return np.full(3, size[0])
    axis = np.abs(rot[:, 2])
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return size[1] * axis + size[0]
    assert kind == mujoco.mjtGeom.mjGEOM_CYLINDER, f"geom {g}: not a primitive"
    return size[1] * axis + size[0] * np.sqrt(np.clip(1.0 - axis**2, 0.0, None))


def scene_of(name: str, pairs: int | None = None):
    """The one-arm scene of arm type ``name``; ``pairs``: only its first so many self pairs."""
    cfg = load_scene_config(DATA / "scenes" / f"single_{name}.yaml")
    if pairs is not None:
        at = cfg["arm_types"][name]
        at["self_collision_pairs"] = at["self_collision_pairs"][:pairs]
    return load_scene(parse_scene_spec(cfg), dtype=torch.float64, compiled=False)


def compare(name: str, n: int, scene=None, seed: int = 0) -> dict:
    """n random configurations: the largest frame error against MuJoCo's bodies, and per
    configuration whether MuJoCo finds a contact between links no joint joins and whether the
    boxes are in collision."""
    m = MODELS[name]
    scene = scene_of(name) if scene is None else scene
    model = collision_model(m.xml)
    data, link = mujoco.MjData(model), link_of_body(model)
    frames = [f.name for f in scene.spec.arm_types[name].frames]
    bodies = [model.body(f).id for f in frames]
    hinges = hinge_addresses(model)
    fingers = [model.joint(j).qposadr[0] for j in m.fingers]
    assert len(hinges) == scene.dof
    q = scene.sample_uniform(n, torch.Generator().manual_seed(seed)).double()
    opening = np.random.default_rng(seed).uniform(*m.finger_range, size=n)
    boxes = scene.in_collision(q).numpy()
    pos, rot = (x.numpy() for x in scene.frames(q)[0])
    contact, err = np.zeros(n, dtype=bool), 0.0
    for i in range(n):
        data.qpos[:] = 0.0
        data.qpos[hinges], data.qpos[fingers] = q[i].numpy(), opening[i]
        mujoco.mj_forward(model, data)
        err = max(
            err,
            np.abs(data.xpos[bodies] - pos[i]).max(),
            np.abs(data.xmat[bodies].reshape(-1, 3, 3) - rot[i]).max(),
        )
        for c in data.contact[: data.ncon]:
            b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
            contact[i] |= self_contact(link, b1, b2, m.never) and c.dist <= 0.0
    return {"frame_error": err, "contact": contact, "boxes": boxes}


@pytest.mark.parametrize("name", list(MODELS))
def test_every_collision_geom_lies_inside_a_box_of_its_link(name):
    """Each geom of the published collision model, in the frame of its body (a body without a
    frame: its nearest ancestor's), inside one box of that frame, the fingers closed and open
    (to 1 um: the boxes are the geoms' exact enclosing boxes, and MuJoCo's poses of them carry
    rounding of about 1e-9 m)."""
    m, scene = MODELS[name], scene_of(name)
    at = scene.spec.arm_types[name]
    frames = {f.name for f in at.frames}
    model = collision_model(m.xml)
    data = mujoco.MjData(model)
    outside = []
    for opening in {m.finger_range[0], m.finger_range[1]}:
        for j in m.fingers:
            data.joint(j).qpos[:] = opening
        mujoco.mj_kinematics(model, data)
        for g in range(model.ngeom):
            body = model.geom_bodyid[g]
            while model.body(body).name not in frames and model.body_parentid[body] != 0:
                body = model.body_parentid[body]
            frame = model.body(body).name if model.body(body).name in frames else "base"
            r = data.xmat[body].reshape(3, 3)
            centre = r.T @ (data.geom_xpos[g] - data.xpos[body])
            half = half_extents(model, g, r.T @ data.geom_xmat[g].reshape(3, 3))
            if not any(
                np.all(np.abs(centre - np.asarray(b.center)) + half <= np.asarray(b.size) / 2 + 1e-6)
                for b in at.boxes
                if b.frame == frame
            ):
                outside.append((model.geom(g).name or g, opening))
    assert outside == []


@pytest.mark.parametrize("name", list(MODELS))
def test_the_boxes_are_conservative_and_follow_the_published_kinematics(name):
    """10,000 random configurations (the figures in docs/arms.md): the frames are MuJoCo's bodies
    to rounding; every configuration with a contact in MuJoCo is in collision for the boxes;
    the boxes refuse few of the free ones."""
    r = compare(name, 10_000)
    assert r["frame_error"] < 1e-9
    assert r["contact"].sum() > 50  # the published model does collide: there is something to miss
    assert not (r["contact"] & ~r["boxes"]).any()
    free = ~r["contact"]
    assert (r["boxes"] & free).sum() / free.sum() < 0.2


def test_the_comparison_finds_a_box_model_that_misses_contacts():
    """The same comparison with the UR5e's self pairs cut to two finds configurations that
    MuJoCo puts in contact and the boxes call free."""
    r = compare("ur5e", 2000, scene=scene_of("ur5e", pairs=2))
    assert (r["contact"] & ~r["boxes"]).sum() > 10


#: the shipped cells of industrial arms (conf/scene), each against its arms' published models
CELLS = ("dual_ur5e", "dual_panda")


def cell_model(scene):
    """The cell in MuJoCo: each arm's published collision model at its base pose (its names
    prefixed ``<arm>/``) and the obstacles as box geoms of the world, every geom able to collide
    with every other, parent filtering off."""
    spec = mujoco.MjSpec()
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
    for arm in scene.spec.arms:
        child = mujoco.MjSpec.from_file(str(MODELS[arm.type].xml))
        spec.option.integrator = child.option.integrator
        for key in list(child.keys):  # a keyframe of one arm does not fit the cell's qpos
            child.delete(key)
        spec.worldbody.add_frame(pos=arm.pos, quat=quat_of(arm.rot)).attach_body(
            child.worldbody.first_body(), f"{arm.name}/", ""
        )
    for o in scene.spec.obstacles:
        spec.worldbody.add_geom(
            name=o.name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=o.center,
            quat=quat_of(o.rot),
            size=np.asarray(o.size) / 2,
        )
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 1, 1
    return spec.compile()


def compare_cell(name: str, n: int, seed: int = 0, boxes: str | None = None) -> dict:
    """n random configurations of the cell (within its ranges): per configuration whether MuJoCo
    finds a contact (between two arms, an arm and an obstacle, or two links of one arm that no
    joint joins and MoveIt does not mark "Never") and whether the boxes are in collision (those
    of the scene file ``boxes`` if given, with the same arms)."""
    scene = load_scene(name, dtype=torch.float64, compiled=False)
    model = cell_model(scene)
    box_scene = scene if boxes is None else load_scene(boxes, dtype=torch.float64, compiled=False)
    data, link = mujoco.MjData(model), link_of_body(model)
    arm_of = [
        model.body(b).name.split("/")[0] if "/" in model.body(b).name else None for b in range(model.nbody)
    ]
    hinges = hinge_addresses(model)
    assert len(hinges) == scene.dof  # the arms in the scene's order, each its joints in order
    fingers = [
        model.joint(f"{arm.name}/{j}").qposadr[0] for arm in scene.spec.arms for j in MODELS[arm.type].fingers
    ]
    never = {arm.name: MODELS[arm.type].never for arm in scene.spec.arms}
    rng = np.random.default_rng(seed)
    q = scene.sample_uniform(n, torch.Generator().manual_seed(seed)).double()
    ranges = np.array(
        [MODELS[arm.type].finger_range for arm in scene.spec.arms for _ in MODELS[arm.type].fingers]
    ).reshape(-1, 2)
    opening = rng.uniform(ranges[:, 0], ranges[:, 1], size=(n, len(fingers)))
    in_collision = box_scene.in_collision(q).numpy()
    contact = np.zeros(n, dtype=bool)
    for i in range(n):
        data.qpos[:] = 0.0
        data.qpos[hinges], data.qpos[fingers] = q[i].numpy(), opening[i]
        mujoco.mj_forward(model, data)
        for c in data.contact[: data.ncon]:
            if c.dist > 0.0:
                continue
            b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
            if arm_of[b1] is None or arm_of[b2] is None or arm_of[b1] != arm_of[b2]:
                contact[i] = True
            else:
                contact[i] |= self_contact(link, b1, b2, never[arm_of[b1]])
    return {"contact": contact, "boxes": in_collision}


@pytest.mark.parametrize("name", CELLS)
def test_a_cells_boxes_are_conservative(name):
    """10,000 random configurations of the cell (the figures in docs/arms.md): every one where
    MuJoCo with the published collision models finds a contact is in collision for the boxes."""
    r = compare_cell(name, 10_000)
    missed = int((r["contact"] & ~r["boxes"]).sum())
    free = ~r["contact"]
    REPORT.append(
        f"{name}: of 10,000 configurations {int(r['contact'].sum())} in contact (published models), "
        f"{missed} missed by the boxes, {int((r['boxes'] & free).sum())} of {int(free.sum())} free ones "
        "refused"
    )
    assert r["contact"].sum() > 1000
    assert missed == 0


def test_the_cell_comparison_finds_boxes_that_miss_an_obstacle(tmp_path: Path):
    """The same comparison against the cell without its bin finds the contacts with the bin."""
    cfg = load_scene_config(CELLS[0])
    cfg["obstacles"] = [o for o in cfg["obstacles"] if o["name"] != "bin"]
    assert len(cfg["obstacles"]) == len(load_scene_config(CELLS[0])["obstacles"]) - 1
    path = tmp_path / "no_bin.yaml"
    path.write_text(yaml.safe_dump(cfg))
    r = compare_cell(CELLS[0], 2000, boxes=str(path))
    assert (r["contact"] & ~r["boxes"]).sum() > 50
