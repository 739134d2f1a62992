"""The Scene API: agreement with MuJoCo, known cases, limits, segments and bad input."""

import math

import numpy as np
import pytest
import torch

from mammrl.scene import load_scene
from mammrl.scene.reference import MujocoChecker
from tests.conftest import REPORT, SCENES

HOME = [0.0, -math.pi / 2, math.pi / 2]  # link 2 up, link 3 forward: free for both arms
BAR_ANGLE = math.atan2(0.18, 0.25)  # arm 1's base -> the bar's axis


@pytest.mark.parametrize("name", SCENES)
def test_torch_checker_agrees_with_mujoco(name):
    scene = load_scene(name)
    ref = MujocoChecker(scene.spec)
    q = scene.sample_uniform(20_000, torch.Generator().manual_seed(7))
    ours = scene.in_collision(q).numpy()
    theirs = ref.in_collision(q)
    disagree = np.nonzero(ours != theirs)[0]
    rate = 1 - len(disagree) / len(q)
    REPORT.append(
        f"torch vs MuJoCo checker on {name}: agreement {rate:.5f} on {len(q):,} configurations "
        f"({len(disagree)} disagreements, {theirs.mean():.3f} in collision)"
    )
    if len(disagree):
        dist = ref.min_distance(q[disagree])
        assert np.all(np.abs(dist) < 1e-4), f"{name}: disagreements away from contact, distances {dist[:5]}"
    assert 0.2 < theirs.mean() < 0.9  # the check is not trivially all-free or all-colliding


@pytest.mark.parametrize("name", ["dual_arm", "dual_arm_4dof"])
def test_checker_is_exact_outside_the_limits(name):
    """Pairs culled as unreachable inside the limits are still tested beyond them."""
    scene = load_scene(name)
    ref = MujocoChecker(scene.spec)
    g = torch.Generator().manual_seed(8)
    q = (torch.rand(5000, scene.dof, generator=g) * 2 - 1) * math.pi
    assert (~scene.within_limits(q)).float().mean() > 0.9
    ours, theirs = scene.in_collision(q).numpy(), ref.in_collision(q)
    disagree = np.nonzero(ours != theirs)[0]
    if len(disagree):
        assert np.all(np.abs(ref.min_distance(q[disagree])) < 1e-4)
    # self-collisions (all culled inside the limits of dual_arm) are found out here
    assert any(a.split("/")[0] == b.split("/")[0] for row in scene.colliding_pairs(q[:500]) for a, b in row)


def test_dual_arm_collision_fraction_matches_reference(dual_arm):
    """The reference: about 36% of uniform configurations collide."""
    q = dual_arm.sample_uniform(100_000, torch.Generator().manual_seed(0))
    frac = dual_arm.in_collision(q).float().mean().item()
    assert 0.34 < frac < 0.40


@pytest.mark.parametrize(
    "q,pairs",
    [
        (HOME + HOME, []),
        ([0.0, -1.0, 1.5] + [0.3, -2.0, 2.0], []),
        ([BAR_ANGLE] + HOME[1:] + HOME, [("arm1/gripper", "bar")]),
        (HOME + [math.atan2(0.18 - 0.35, 0.25)] + HOME[1:], [("arm2/gripper", "bar")]),
        (HOME + [math.pi / 2] + HOME[1:], []),  # arm 2 turned away from the bar
        ([0.0, -0.8, 2.6] + HOME, [("arm1/gripper", "floor")]),
    ],
)
def test_known_configurations(dual_arm64, q, pairs):
    ref = MujocoChecker(dual_arm64.spec)
    assert dual_arm64.within_limits(q)
    assert dual_arm64.colliding_pairs(q)[0] == pairs
    assert bool(dual_arm64.in_collision(q)) == bool(pairs) == bool(ref.in_collision([q])[0])


def test_arms_facing_each_other_collide_only_with_each_other(dual_arm64):
    q = [math.pi / 2, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2]
    found = dual_arm64.colliding_pairs(q)[0]
    assert found and all(a.startswith("arm1/") and b.startswith("arm2/") for a, b in found)
    assert ("arm1/gripper", "arm2/gripper") in found


def test_self_collision_only():
    """The paper's limits keep an arm clear of itself; the unlocked wrist can fold into the base."""
    scene = load_scene("dual_arm_4dof", dtype=torch.float64)
    q = [0.0, -math.pi / 2, 2.5, 1.9] + [0.0, -math.pi / 2, math.pi / 2, 0.0]
    assert scene.within_limits(q)
    found = scene.colliding_pairs(q)[0]
    assert found and all(a.startswith("arm1/") and b.startswith("arm1/") for a, b in found)
    assert ("arm1/base", "arm1/gripper") in found
    assert _mujoco_names(found) == MujocoChecker(scene.spec).contact_pairs([q])[0]
    # In the 3-DOF scene the same fold needs q3 beyond its limit: link 3 folded back over link 2.
    dual = load_scene("dual_arm", dtype=torch.float64)
    q3 = [0.0, 0.0, -math.radians(150)] + HOME
    assert not dual.within_limits(q3)
    found = dual.colliding_pairs(q3)[0]
    assert found and all(a.startswith("arm1/") and b.startswith("arm1/") for a, b in found)
    assert _mujoco_names(found) == MujocoChecker(dual.spec).contact_pairs([q3])[0]
    assert dual.in_collision(q3)


def _mujoco_names(pairs: list[tuple[str, str]]) -> set[frozenset[str]]:
    """Scene pair names ("arm1/gripper") as MuJoCo geom names ("arm1_gripper")."""
    from mammrl.scene.mjcf import geom_name

    return {frozenset(geom_name(*n.split("/")) if "/" in n else n for n in pair) for pair in pairs}


@pytest.mark.parametrize("name", SCENES)
def test_colliding_pairs_are_mujocos_contacts(name):
    """On random configurations, every pair the checker reports is a MuJoCo contact and back."""
    scene = load_scene(name, dtype=torch.float64)
    q = scene.sample_uniform(200, torch.Generator().manual_seed(11))
    ours = [_mujoco_names(p) for p in scene.colliding_pairs(q)]
    theirs = MujocoChecker(scene.spec).contact_pairs(q)
    assert ours == theirs and sum(map(len, ours)) > 30


def test_within_limits_is_strict(dual_arm):
    low, high = dual_arm.joint_low, dual_arm.joint_high
    mid = (low + high) / 2
    assert dual_arm.within_limits(mid)
    for j in range(dual_arm.dof):
        for edge in (low[j], high[j]):
            q = mid.clone()
            q[j] = edge
            assert not dual_arm.within_limits(q)
    q = torch.stack([mid, low, high])
    assert dual_arm.within_limits(q).tolist() == [True, False, False]


def test_is_valid_combines_limits_and_collision(dual_arm):
    q = torch.tensor([HOME + HOME, [BAR_ANGLE] + HOME[1:] + HOME, [0.0, -0.5, 1.0] + HOME])
    assert dual_arm.is_valid(q).tolist() == [True, False, False]  # free, bar, q2 above its limit


def test_segment_through_the_bar(dual_arm):
    """Both ends free, the middle sweeps arm 1's gripper through the bar."""
    q0 = torch.tensor([-0.5] + HOME[1:] + HOME)
    q1 = torch.tensor([1.6] + HOME[1:] + HOME)
    assert dual_arm.is_valid(torch.stack([q0, q1])).all()
    assert not dual_arm.segment_valid(q0, q1, max_step=0.05)
    # points alone at a spacing coarser than the bar's angular width skip it ...
    assert dual_arm.segment_valid(q0, q1, max_step=10.0, certified=False)
    # ... a certified check, at any spacing, does not
    assert not dual_arm.segment_valid(q0, q1, max_step=10.0)
    q_far = torch.tensor([-1.0] + HOME[1:] + HOME)
    assert dual_arm.segment_valid(q0, q_far, max_step=0.05)


def test_segment_valid_matches_dense_sampling(dual_arm):
    g = torch.Generator().manual_seed(3)
    q0, q1 = dual_arm.sample_uniform(300, g), dual_arm.sample_uniform(300, g)
    step = 0.02
    got = dual_arm.segment_valid(q0, q1, step, certified=False)
    misses = 0
    for i in range(len(q0)):  # an independent check, ten times finer than the step
        n = 10 * math.ceil(float(torch.linalg.vector_norm(q1[i] - q0[i])) / step)
        t = torch.linspace(0, 1, n + 1).unsqueeze(-1)
        fine = bool(dual_arm.is_valid(q0[i] + t * (q1[i] - q0[i])).all())
        assert bool(got[i]) or not fine, f"segment {i}: refused, but valid at step {step / 10}"
        misses += bool(got[i]) and not fine  # a collision thinner than the step, between its points
    assert 0 < got.float().mean() < 1
    assert misses <= 0.02 * len(q0)


def test_segment_valid_chunks_long_batches():
    """The torch checker split into chunks of 256 points answers as the one-chunk torch
    checker and the compiled one (on a CPU a scene checks segments with the compiled kernel,
    so both torch scenes are asked for explicitly)."""
    scene = load_scene("dual_arm", chunk_size=256, compiled=False)
    g = torch.Generator().manual_seed(4)
    q0, q1 = scene.sample_uniform(200, g), scene.sample_uniform(200, g)
    big = load_scene("dual_arm", chunk_size=10**9, compiled=False)
    assert not scene.use_compiled and not big.use_compiled
    chunked = scene.segment_valid(q0, q1, 0.05)
    assert torch.equal(chunked, big.segment_valid(q0, q1, 0.05))
    assert torch.equal(chunked, load_scene("dual_arm").segment_valid(q0, q1, 0.05))
    assert 0 < chunked.float().mean() < 1


def test_unbatched_inputs(dual_arm):
    q = torch.tensor(HOME + HOME)
    assert dual_arm.in_collision(q).shape == ()
    assert dual_arm.in_collision(q.numpy()).shape == ()
    assert dual_arm.in_collision([HOME + HOME]).shape == (1,)
    assert dual_arm.segment_valid(q, q, 0.1).shape == ()


@pytest.mark.parametrize(
    "bad,error,message",
    [
        (torch.zeros(4, 5), ValueError, r"q must have shape \(B, 6\) or \(6,\), got \(4, 5\)"),
        (torch.zeros(2, 3, 6), ValueError, r"got \(2, 3, 6\)"),
        (torch.tensor([[0.0, 0, 0, 0, 0, float("nan")]]), ValueError, r"q contains NaN or inf \(rows \[0\]"),
        (np.array([[0.0] * 6, [0.0, 0, 0, float("inf"), 0, 0]]), ValueError, r"rows \[1\]"),
        ("0 0 0 0 0 0", TypeError, r"q must be numeric"),
        ([["a"] * 6], TypeError, r"q must be numeric"),
        (torch.zeros(6, dtype=torch.bool), TypeError, r"floating-point"),
        (None, TypeError, r"q must be numeric"),
    ],
)
def test_bad_configurations(dual_arm, bad, error, message):
    for method in (dual_arm.in_collision, dual_arm.within_limits, dual_arm.is_valid, dual_arm.boxes):
        with pytest.raises(error, match=message):
            method(bad)


def test_bad_segments(dual_arm):
    q = torch.zeros(3, 6)
    with pytest.raises(ValueError, match=r"q0 and q1 must have the same shape"):
        dual_arm.segment_valid(q, torch.zeros(2, 6), 0.1)
    with pytest.raises(ValueError, match=r"max_step must be a positive finite number, got 0"):
        dual_arm.segment_valid(q, q, 0)
    with pytest.raises(ValueError, match=r"got nan"):
        dual_arm.segment_valid(q, q, float("nan"))
    with pytest.raises(ValueError, match=r"q1 contains NaN"):
        dual_arm.segment_valid(q, torch.full((3, 6), float("nan")), 0.1)


def test_culling_never_drops_a_colliding_pair(dual_arm):
    """Pairs dropped at build time (unreachable) never intersect on sampled configurations."""
    q = dual_arm.sample_uniform(20_000, torch.Generator().manual_seed(11))
    dropped = set(dual_arm.pairs) - set(dual_arm.live_pairs)
    assert len(dropped) > 20
    dropped_names = {dual_arm.pair_names[dual_arm.pairs.index(p)] for p in dropped}
    hit = {p for row in dual_arm.colliding_pairs(q) for p in row}
    assert not (hit & dropped_names)


def test_mjcf_model_has_the_scene_pairs_and_joint_order(dual_arm):
    model = dual_arm.mjcf_model()
    pairs = model.contact.get_children("pair")
    assert len(pairs) == len(dual_arm.pairs)
    joints = [j.name for j in model.find_all("joint")]
    assert joints == [n.replace("/", "_") for n in dual_arm.joint_names]
    assert all(g.contype == 0 and g.conaffinity == 0 for g in model.find_all("geom"))


def test_to_device_and_dtype():
    scene = load_scene("dual_arm", dtype=torch.float64).to("cpu")
    assert scene.joint_low.dtype == torch.float64 and scene.in_collision(torch.zeros(2, 6)).shape == (2,)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu():
    cpu, gpu = load_scene("dual_arm"), load_scene("dual_arm", device="cuda")
    q = cpu.sample_uniform(50_000, torch.Generator().manual_seed(5))
    assert torch.equal(cpu.in_collision(q), gpu.in_collision(q.cuda()).cpu())
    q0, q1 = q[:500], q[500:1000]
    assert torch.equal(cpu.segment_valid(q0, q1, 0.05), gpu.segment_valid(q0.cuda(), q1.cuda(), 0.05).cpu())


def test_kernel_geometry_matches_public_boxes(dual_arm64):
    q = dual_arm64.sample_uniform(64, torch.Generator().manual_seed(9))
    centres, rots, half = dual_arm64.boxes(q)
    kc, ke, kr = dual_arm64.kinematics.moving_box_geometry(q.T.contiguous())
    first = {0: 0, 1: 6}
    for row, (arm, k) in enumerate(dual_arm64.kinematics.moving_boxes):
        i = first[arm] + k
        torch.testing.assert_close(kc[row].T, centres[:, i])
        torch.testing.assert_close(
            kr[dual_arm64.kinematics.moving_box_frame[row]].permute(2, 0, 1), rots[:, i]
        )
        torch.testing.assert_close(ke[row].T, (rots[:, i].abs() * half[i]).sum(-1))


def test_mixed_arm_types_in_one_scene():
    """Arms of different types (3 and 4 joints) in one scene: kinematics groups them per type."""
    import yaml

    from mammrl.paths import conf_dir
    from mammrl.scene import parse_scene_spec

    three = yaml.safe_load((conf_dir() / "scene" / "dual_arm.yaml").read_text())
    three["defaults"].insert(1, {"/arm_type@arm_types.omx4": "omx4"})
    three["arms"] = [
        {"name": "left", "type": "omx4", "pos": [0, 0, 0]},
        three["arms"][1],
        {"name": "far", "type": "omx3", "pos": [0.6, 0.0, 0.0], "rpy": [0, 0, 3.14159]},
    ]
    scene = load_scene(parse_scene_spec(three, "mixed"))
    assert scene.dof == 10 and len(scene.kinematics.groups) == 2
    ref = MujocoChecker(scene.spec)
    q = scene.sample_uniform(5000, torch.Generator().manual_seed(10))
    ours, theirs = scene.in_collision(q).numpy(), ref.in_collision(q)
    disagree = np.nonzero(ours != theirs)[0]
    if len(disagree):
        assert np.all(np.abs(ref.min_distance(q[disagree])) < 1e-4)
    assert 0.2 < theirs.mean() < 0.9
    frames = scene.frames(q[:20].double())
    pos, _ = frames[0]
    mpos, _ = ref.body_pose(q[:20], "left_F3")
    np.testing.assert_allclose(pos[:, 3].numpy(), mpos, atol=1e-5)


def _box_vertices(scene, q):
    """(B, K_arm, 8, 3): world corners of every arm box."""
    c, r, h = scene.boxes(q)
    signs = torch.tensor([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=c.dtype)
    local = signs[None] * h[:, None]  # (K, 8, 3)
    k = scene.num_arm_boxes
    return c[:, :k, None] + torch.einsum("bkij,kvj->bkvi", r[:, :k], local[:k])


@pytest.mark.parametrize("name", ["dual_arm", "dual_arm_4dof"])
def test_lever_arms_bound_how_far_box_corners_travel(name):
    """Along a straight joint-space segment, no corner of a box moves further from where it
    started than lever_arms @ |dq|, and every joint that moves a box has a lever arm."""
    scene = load_scene(name)
    g = torch.Generator().manual_seed(5)
    q0 = scene.sample_uniform(400, g)
    q1 = (q0 + 0.4 * (torch.rand(q0.shape, generator=g) - 0.5)).clamp(scene.joint_low, scene.joint_high)
    bound = (q1 - q0).abs() @ scene.lever_arms.T  # (B, K_arm)
    start = _box_vertices(scene, q0)
    worst = torch.zeros_like(bound)
    for t in torch.linspace(0, 1, 21)[1:]:
        moved = torch.linalg.vector_norm(_box_vertices(scene, torch.lerp(q0, q1, t)) - start, dim=-1)
        worst = torch.maximum(worst, moved.amax(-1))
    assert (worst <= bound + 1e-5).all()
    assert (worst > 0.2 * bound).any()  # not a vacuous bound
    # a joint moves exactly the boxes on its own arm after it: perturb one joint at a time
    for j in range(scene.dof):
        dq = torch.zeros(1, scene.dof)
        dq[0, j] = 0.1
        q = scene.sample_uniform(1, g).clamp(scene.joint_low + 0.2, scene.joint_high - 0.2)
        moved = (_box_vertices(scene, q + dq) - _box_vertices(scene, q)).abs().amax((-1, -2))[0] > 1e-6
        assert torch.equal(moved, scene.lever_arms[:, j] > 0), f"joint {j}"


def _grazing_segments(scene, offsets, depths):
    """Arm 1 sweeps joint 1 across the bar with its elbow (joint 3) set so that the gripper
    just reaches the bar: at the elbow angle where the sweep first collides (bisection on a
    1e-4 rad dense check) plus each of ``depths`` (rad; > 0 reaches into the bar, < 0 stops
    short), starting at each of ``offsets`` (rad) before the sweep's nominal start. A shallow
    reach clips the bar's face over a stretch of joint 1 far thinner than 0.01 rad."""

    def sweep(elbow, offset=0.0):
        q0 = torch.tensor([BAR_ANGLE - 0.3 - offset, -math.pi / 2, elbow] + HOME)
        q1 = torch.tensor([BAR_ANGLE + 0.3, -math.pi / 2, elbow] + HOME)
        return q0, q1

    def hits(elbow):
        return not bool(_dense_valid(scene, *(x[None] for x in sweep(elbow)))[0])

    lo, hi = 0.9, 1.0  # the gripper stops short of the bar, then reaches into it
    assert not hits(lo) and hits(hi)
    for _ in range(40):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if hits(mid) else (mid, hi)
    pairs = [sweep(hi + d, o) for d in depths for o in offsets]  # a larger elbow angle reaches further
    return torch.stack([p[0] for p in pairs]), torch.stack([p[1] for p in pairs])


def _dense_valid(scene, q0, q1, step=1e-4):
    return torch.stack(
        [
            scene.is_valid(
                torch.lerp(
                    a, b, torch.linspace(0, 1, int(torch.linalg.vector_norm(b - a) / step) + 2)[:, None]
                )
            ).all()
            for a, b in zip(q0, q1, strict=True)
        ]
    )


@pytest.mark.parametrize("compiled", [True, False])
def test_certified_segments_are_never_valid_where_a_dense_check_finds_a_collision(compiled):
    dual_arm = load_scene("dual_arm", compiled=compiled)
    offsets = [0.001 * k for k in range(10)]
    depths = [1e-6, 1e-5, 3e-5, 1e-4, -1e-4, -1e-3, -1e-2, -5e-2]
    q0, q1 = _grazing_segments(dual_arm, offsets, depths)
    assert dual_arm.is_valid(torch.cat([q0, q1])).all()
    dense = _dense_valid(dual_arm, q0, q1)
    points = dual_arm.segment_valid(q0, q1, 0.01, certified=False)
    certified = dual_arm.segment_valid(q0, q1, 0.01)
    assert int((~dense[10:40]).sum()) == 30 and dense[40:].all()  # reaching 1e-5 rad in clips the bar
    assert int((points & ~dense).sum()) >= 20  # and points 0.01 rad apart miss most of those clips
    assert not (certified & ~dense).any()  # the certified check misses none
    assert not certified[:10].any()  # nor the clips thinner than the dense check's own spacing
    # free segments are refused only when they pass within the margin (millimetres) of the bar
    assert not certified[-20:-10].any() and certified[-10:].all()  # 1e-2 rad short: refused; 5e-2: kept
    # random segments away from a graze keep what the points keep, nearly all
    g = torch.Generator().manual_seed(7)
    a = dual_arm.sample_uniform(300, g)
    b = (a + 0.1 * torch.randn(a.shape, generator=g)).clamp(
        dual_arm.joint_low + 1e-3, dual_arm.joint_high - 1e-3
    )
    coarse, cert = dual_arm.segment_valid(a, b, 0.01, certified=False), dual_arm.segment_valid(a, b, 0.01)
    assert not (cert & ~coarse).any() and int((coarse & ~cert).sum()) <= 0.1 * int(coarse.sum())


@pytest.mark.parametrize(
    "post, expected",
    [
        ({"center": [0.0, 0.0, 0.05], "size": [0.02, 0.02, 0.05]}, [("arm1/base", "post")]),
        (
            {"center": [0.0, 0.175, 0.01], "size": [0.02, 0.36, 0.01]},  # a beam from base to base
            [("arm1/base", "post"), ("arm2/base", "post")],
        ),
    ],
)
def test_static_collision_error_names_exactly_the_touching_pairs(post, expected):
    """A scene whose fixed boxes intersect is refused, naming those pairs and no other (the
    two bases, 0.35 m apart, never touch)."""
    import re

    import yaml

    from mammrl.paths import conf_dir
    from mammrl.scene import SceneError, parse_scene_spec

    spec = yaml.safe_load((conf_dir() / "scene" / "dual_arm.yaml").read_text())
    spec["obstacles"] = [{"name": "post", **post}]
    with pytest.raises(SceneError, match="in collision for every q") as e:
        load_scene(parse_scene_spec(spec, "post"))
    named = re.search(r"static boxes (\[.*\]) intersect", str(e.value)).group(1)
    assert sorted(eval(named)) == expected  # noqa: S307 (the message's own list literal)


def test_to_keeps_the_options_as_with_obstacles_does():
    """``to`` on a device of the same kind keeps chunk_size and the compiled checker (as
    ``with_obstacles`` does) and gives the same answers; on a GPU the compiled checker, CPU-only,
    is off and the chunk size is the GPU's default, and back on a CPU it is on again."""
    scene = load_scene("dual_arm_layouts", chunk_size=1000, compiled=False, dtype=torch.float64)
    fixed = scene.with_obstacles(scene.sample_layouts(1, seed=0)[0])
    for moved in (scene.to("cpu"), fixed.to(torch.device("cpu"))):
        assert (moved.chunk_size, moved.use_compiled, moved.dtype) == (1000, False, torch.float64)
        assert (moved.chunk_size, moved.use_compiled) == (fixed.chunk_size, fixed.use_compiled)
    plain = load_scene("dual_arm")
    assert plain.to("cpu").use_compiled and plain.to("cpu").chunk_size == plain.chunk_size == 8192
    g = torch.Generator().manual_seed(3)
    q0, q1 = fixed.sample_uniform(200, g), fixed.sample_uniform(200, g)
    moved = fixed.to("cpu")
    assert torch.equal(moved.is_valid(q0), fixed.is_valid(q0))
    assert torch.equal(moved.segment_valid(q0, q1, 0.05), fixed.segment_valid(q0, q1, 0.05))
    if torch.cuda.is_available():
        gpu = plain.to("cuda")
        assert gpu.device.type == "cuda" and not gpu.use_compiled and gpu.chunk_size == 262144
        assert gpu.to("cuda").chunk_size == 262144 and not gpu.to("cuda").use_compiled
        back = gpu.to("cpu")
        assert back.use_compiled and back.chunk_size == 8192
        assert torch.equal(
            gpu.segment_valid(q0.float().cuda(), q1.float().cuda(), 0.05).cpu(),
            plain.segment_valid(q0.float(), q1.float(), 0.05),
        )
