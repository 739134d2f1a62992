"""The arm-structured network: equivariant to the order of the arms, independent of their
number, and a drop-in body for every algorithm."""

import math

import pytest
import torch

from mammrl.agents import NetworkConfig, make_algorithm
from mammrl.agents.arm_attention import ArmAttentionNet
from mammrl.envs import make_env
from mammrl.scene import load_scene

ARMS = NetworkConfig(
    actor=[32], critic=[32], arch="arms", arm_embed=16, attention_layers=1, attention_heads=2
)


def _net(scene, **kw) -> ArmAttentionNet:
    torch.manual_seed(0)
    return ArmAttentionNet(scene, 0.3813, ["q", "goal", "delta"], [32], 16, 2, 2, torch.nn.ReLU, **kw)


def _permute(x, perm, n):
    return x.reshape(*x.shape[:-1], -1, n)[..., perm, :].reshape(x.shape)


def test_actor_output_follows_the_arms_and_the_critic_ignores_their_order():
    scene = load_scene("triple_arm")
    actor, critic = _net(scene, per_arm=2), _net(scene, action_in=True, pooled_out=1)
    q, g, a = scene.sample_uniform(5), scene.sample_uniform(5), torch.rand(5, 9) * 2 - 1
    out, value = actor(q, g), critic(q, g, a)
    assert out.shape == (5, 18) and value.shape == (5, 1)
    perm = [2, 0, 1]
    for net in (actor, critic):  # the same arms listed in another order: base poses move too
        net.base = net.base[perm]
    loc, scale = out[:, :9], out[:, 9:]
    p_out = actor(_permute(q, perm, 3), _permute(g, perm, 3))
    torch.testing.assert_close(p_out[:, :9], _permute(loc, perm, 3), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(p_out[:, 9:], _permute(scale, perm, 3), atol=1e-5, rtol=1e-5)
    p_val = critic(_permute(q, perm, 3), _permute(g, perm, 3), _permute(a, perm, 3))
    torch.testing.assert_close(p_val, value, atol=1e-5, rtol=1e-5)


def test_weights_for_three_arms_plan_four():
    """No weight depends on the arm count: a 3-arm network's weights load into a 4-arm one
    and give every one of its 12 joints a finite output."""
    three, four = _net(load_scene("triple_arm"), per_arm=1), _net(load_scene("quad_arm"), per_arm=1)
    four.load_state_dict(three.state_dict())
    quad = load_scene("quad_arm")
    q, g = quad.sample_uniform(4), quad.sample_uniform(4)
    assert four(q, g).shape == (4, 12) and torch.isfinite(four(q, g)).all()
    with pytest.raises(ValueError, match="arms of 3 joints, scene 'dual_arm_4dof' has 4"):
        three.rebind(load_scene("dual_arm_4dof"))


@pytest.mark.parametrize("name", ["sac", "td3"])
def test_algorithms_train_with_the_arm_network(name):
    torch.manual_seed(0)
    env = make_env("triple_arm", num_envs=8, seed=0, max_steps=10)
    algo = make_algorithm(name, env.scene, env.config.alpha, env.action_spec_unbatched, ARMS)
    batch = env.rollout(4).reshape(-1)
    before = {k: v.clone() for k, v in algo.loss_module.state_dict().items() if "actor" in k}
    metrics = [algo.update(batch.clone()) for _ in range(4)]
    for i, m in enumerate(metrics):  # TD3 reports no actor loss before its first delayed update
        assert all(
            math.isfinite(v) or (k == "loss/actor" and i < algo.cfg.policy_delay - 1) for k, v in m.items()
        )
    after = algo.loss_module.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)
    td = algo.actor(env.reset())
    assert td["action"].shape == (8, 9) and td["action"].abs().max() <= 1


def test_mixed_joint_counts_are_refused():
    spec = load_scene("dual_arm_4dof").spec
    from dataclasses import replace

    from mammrl.scene import Scene

    arms = (spec.arms[0], replace(spec.arms[1], type="omx3"))
    mixed = replace(
        spec, arm_types={**spec.arm_types, "omx3": load_scene("dual_arm").spec.arm_types["omx3"]}, arms=arms
    )
    with pytest.raises(ValueError, match="needs arms with equal joint counts"):
        _net(Scene(mixed), per_arm=1)


def test_transferred_weights_act_like_the_network_rebound_to_the_new_arms():
    """transfer_weights carries a 2-arm SAC's networks to a 3-arm one: its actor is the
    2-arm network rebound to the three arms (ArmAttentionNet.rebind), its scene buffers and
    target entropy are the 3-arm scene's own."""
    import copy

    from torchrl.data import Bounded

    from mammrl.agents.checkpoint import CheckpointError, transfer_weights

    def algo(scene, net=ARMS):
        torch.manual_seed(len(scene.spec.arms))  # different initial weights per arm count
        spec = Bounded(-1.0, 1.0, shape=(scene.dof,), dtype=scene.dtype)
        return make_algorithm("sac", scene, 0.3813, spec, net, target_entropy=-1.0)  # per joint

    dual, triple = load_scene("dual_arm"), load_scene("triple_arm")
    two, three = algo(dual), algo(triple)
    n = transfer_weights(three, {"algorithm": two.state_dict()}, "two.pt")
    assert n > 0
    rebound = copy.deepcopy(next(m for m in two.actor.modules() if isinstance(m, ArmAttentionNet)))
    rebound.rebind(triple)
    moved = next(m for m in three.actor.modules() if isinstance(m, ArmAttentionNet))
    q, g = triple.sample_uniform(6), triple.sample_uniform(6)
    with torch.no_grad():
        torch.testing.assert_close(moved(q, g), rebound(q, g))
    state = three.loss_module.state_dict()
    bases = [v for k, v in state.items() if k.startswith("actor_network_params.") and k.endswith(".base")]
    assert [b.shape for b in bases] == [(3, 9)]
    assert float(state["_target_entropy"]) == -9.0  # its own 9 joints, not the 6 it came from
    mlp = NetworkConfig(actor=[32], critic=[32])
    with pytest.raises(CheckpointError, match=r"two.pt do not fit .*shape .*only network.arch=arms"):
        transfer_weights(algo(triple, mlp), {"algorithm": algo(dual, mlp).state_dict()}, "two.pt")


def test_the_output_depends_on_each_arms_base_pose():
    """Two arms with the same joints and the same goal differ only in where they stand: the
    base-pose token must tell them apart (without it, attention over identical tokens gives
    both arms the same action, and the critic does not notice the arms being moved)."""
    scene = load_scene("dual_arm")
    actor, critic = _net(scene, per_arm=2), _net(scene, action_in=True, pooled_out=1)
    assert not torch.equal(actor.base[0], actor.base[1])  # the two bases differ
    q, g = scene.sample_uniform(4), scene.sample_uniform(4)
    q[:, 3:], g[:, 3:] = q[:, :3], g[:, :3]  # arm 2 is given arm 1's joints and goal
    a = torch.rand(4, 3) * 2 - 1
    a = torch.cat([a, a], dim=1)
    with torch.no_grad():
        loc = actor(q, g)[:, :6]
        assert (loc[:, :3] - loc[:, 3:]).abs().max() > 1e-3
        value = critic(q, g, a)
        critic.base = critic.base + torch.tensor([0.0, 0.0, 0.2, 0, 0, 0, 0, 0, 0])  # both arms raised
        assert (critic(q, g, a) - value).abs().max() > 1e-4


# --------------------------------------------------------------------------- boxes as tokens


def _shifted(name: str, by: tuple[float, float]):
    """The scene with every base and box moved by ``by`` (x, y)."""
    from dataclasses import replace

    from mammrl.scene import Scene

    spec = load_scene(name).spec
    dx = torch.tensor([*by, 0.0]).numpy()
    arms = tuple(replace(a, pos=tuple(float(x) for x in a.pos + dx)) for a in spec.arms)
    obstacles = tuple(replace(o, center=tuple(float(x) for x in o.center + dx)) for o in spec.obstacles)
    return Scene(replace(spec, arms=arms, obstacles=obstacles))


def test_box_tokens_are_the_cells_boxes_from_its_centre():
    from mammrl.agents.arm_attention import box_tokens

    centre, fixed, rows = box_tokens(load_scene("triple_arm"))  # three bases around the post
    torch.testing.assert_close(centre, torch.zeros(3), atol=1e-7, rtol=0)
    post = [0.0, 0.0, 1.0, 0.05, 0.05, 1.0, 1, 0, 0, 0, 1, 0]  # centre, half size (over 0.5 m), rot
    torch.testing.assert_close(fixed, torch.tensor([post]), atol=1e-6, rtol=0)  # the floor left out
    assert rows.tolist() == []
    centre, fixed, rows = box_tokens(load_scene("dual_arm_layouts"))
    torch.testing.assert_close(centre, torch.tensor([0.0, 0.175, 0.0]))
    assert fixed.shape == (0, 12) and rows.tolist() == [0, 1]  # the post and the beam are drawn


def test_boxes_change_the_output_their_order_and_the_cells_place_do_not():
    scene = load_scene("dual_arm_layouts")
    actor = _net(scene, per_arm=2, obstacles=True)
    q, g = scene.sample_uniform(4), scene.sample_uniform(4)
    layout = torch.from_numpy(scene.sample_layouts(4, seed=0)).float()
    with torch.no_grad():
        out = actor(q, g, layout)
        moved = layout.clone()
        moved[:, 0, 0] += 0.05  # the post 5 cm further out
        assert (actor(q, g, moved) - out).abs().max() > 1e-4
        torch.testing.assert_close(actor(q, g, layout.flip(1)), out, atol=1e-5, rtol=1e-5)
    triple, far = load_scene("triple_arm"), _shifted("triple_arm", (0.4, -0.3))
    net = _net(triple, per_arm=2, obstacles=True)
    there = _net(far, per_arm=2, obstacles=True)
    there.load_state_dict(net.state_dict())
    q, g = triple.sample_uniform(5), triple.sample_uniform(5)
    with torch.no_grad():
        torch.testing.assert_close(there(q, g), net(q, g), atol=1e-5, rtol=1e-5)
        plain = _net(triple, per_arm=2)  # without box tokens the bases are read where they stand
        plain_far = _net(far, per_arm=2)
        plain_far.load_state_dict(plain.state_dict())
        assert (plain_far(q, g) - plain(q, g)).abs().max() > 1e-4


def test_weights_reading_one_box_plan_a_cell_of_five_arms_and_two_boxes():
    three = _net(load_scene("triple_arm"), per_arm=1, obstacles=True)
    cell = load_scene("workcells")
    five = _net(cell, per_arm=1, obstacles=True)
    five.load_state_dict(three.state_dict())
    assert five.fixed_boxes.shape == (2, 12)  # the post and the beam
    q, g = cell.sample_uniform(3), cell.sample_uniform(3)
    assert five(q, g).shape == (3, 15) and torch.isfinite(five(q, g)).all()
    three.rebind(cell)
    with torch.no_grad():
        torch.testing.assert_close(three(q, g), five(q, g))
    with pytest.raises(ValueError, match="these weights read no layout; scene 'dual_arm_layouts' draws one"):
        three.rebind(load_scene("dual_arm_layouts"))


def test_a_network_that_cannot_read_the_scenes_obstacles_is_refused():
    with pytest.raises(ValueError, match="does not read a layout without network.obstacle_tokens=true"):
        _net(load_scene("dual_arm_layouts"), per_arm=1)
    with pytest.raises(ValueError, match="does not read moving obstacles; scene 'dual_arm_moving'"):
        _net(load_scene("dual_arm_moving"), per_arm=1, obstacles=True)
    with pytest.raises(ValueError, match="network.obstacle_tokens=true needs network.arch=arms"):
        NetworkConfig(obstacle_tokens=True)


def test_sac_trains_the_box_encoder_on_a_layout_scene():
    from dataclasses import replace

    torch.manual_seed(0)
    env = make_env("dual_arm_layouts", num_envs=8, seed=0, max_steps=10)
    algo = make_algorithm(
        "sac", env.scene, env.config.alpha, env.action_spec_unbatched, replace(ARMS, obstacle_tokens=True)
    )
    batch = env.rollout(4).reshape(-1)
    before = {k: v.clone() for k, v in algo.loss_module.state_dict().items() if "box_encoder" in k}
    assert before and any("actor" in k for k in before) and any("qvalue" in k for k in before)
    metrics = [algo.update(batch.clone()) for _ in range(3)]
    assert all(math.isfinite(v) for m in metrics for v in m.values())
    after = algo.loss_module.state_dict()
    assert all(not torch.equal(before[k], after[k]) for k in before if "target" not in k)
    td = algo.actor(env.reset())
    assert td["action"].shape == (8, 6) and td["action"].abs().max() <= 1


def test_a_network_on_a_familys_cells_acts_as_its_weights_do_in_each_cell_alone():
    """One network on the family's template, each row a drawn cell of 2 to 6 arms: its actor's
    outputs for the arms that are there and its critic's value equal those of the same weights
    in each cell's own scene (its boxes fixed there), whatever the empty slots hold."""
    import numpy as np

    from mammrl.scene.cells import load_cell_scene

    template = load_cell_scene("workcells")
    torch.manual_seed(0)
    actor = _net(template, per_arm=2, obstacles=True)
    critic = _net(template, pooled_out=1, obstacles=True)
    cells = torch.tensor(template.sample_layouts(6, seed=4), dtype=torch.float32)
    arms = template.cells.arms_present(cells).sum(-1)
    assert len(set(arms.tolist())) > 2
    g = torch.Generator().manual_seed(1)
    q, goal = template.sample_uniform(6, g), template.sample_uniform(6, g)
    junk = q.clone()
    junk[~template.cells.joint_mask(cells)] = 9.0  # the empty slots' joints: no effect
    out, value = actor(junk, goal, cells).reshape(6, 2, 18), critic(q, goal, cells)
    mask = template.cells.joint_mask(cells)
    for i in range(6):
        own = template.cell_scene(cells[i].double())
        mine = _net(own, per_arm=2, obstacles=True)
        mine.load_state_dict(actor.state_dict())
        theirs = _net(own, pooled_out=1, obstacles=True)
        theirs.load_state_dict(critic.state_dict())
        qi, gi = q[i][mask[i]][None], goal[i][mask[i]][None]
        expected = mine(qi, gi).reshape(2, -1)
        torch.testing.assert_close(out[i][:, mask[i]], expected, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(value[i], theirs(qi, gi)[0], atol=1e-5, rtol=1e-5)
    moved = cells.clone()
    moved[:, template.cells.num_arms, 0] += 0.05  # each cell's first box, 5 cm along x
    assert not np.allclose(out.detach(), actor(junk, goal, moved).reshape(6, 2, 18).detach())


def test_the_mlp_or_a_network_blind_to_boxes_is_refused_on_a_family():
    from mammrl.agents.networks import make_value
    from mammrl.scene.cells import load_cell_scene

    template = load_cell_scene("workcells")
    with pytest.raises(ValueError, match="network.obstacle_tokens=true"):
        _net(template, pooled_out=1)
    with pytest.raises(ValueError, match="network.arch=arms"):
        make_value(template, 0.3813, NetworkConfig())


def test_on_a_family_the_actors_density_and_the_temperature_count_the_present_joints_only():
    """The actor's log-density on a family's template is the TanhNormal log-density of the
    present joints plus minus the target entropy per empty joint: the alpha loss is then
    zero exactly when the present joints' entropy is ``target_entropy`` per present joint,
    whatever the cell's arm count."""
    from dataclasses import replace

    from tensordict import TensorDict
    from torchrl.modules import TanhNormal

    from mammrl.agents.networks import MaskedTanhNormal
    from mammrl.scene.cells import load_cell_scene

    template = load_cell_scene("workcells")
    from torchrl.data import Bounded

    spec = Bounded(-torch.ones(template.dof), torch.ones(template.dof), shape=(template.dof,))
    net = replace(ARMS, obstacle_tokens=True)
    algo = make_algorithm("sac", template, 0.3813, spec, net)
    assert algo.cfg.target_entropy == -1.0
    cells = torch.tensor(template.sample_layouts(6, seed=4), dtype=torch.float32)
    g = torch.Generator().manual_seed(1)
    q, goal = template.sample_uniform(6, g).float(), template.sample_uniform(6, g).float()
    td = TensorDict({"observation": q, "desired_goal": goal, "obstacles": cells}, batch_size=[6])
    dist = algo.actor.get_dist(td)
    assert isinstance(dist, MaskedTanhNormal)
    action, log_prob = dist.rsample_and_log_prob()
    mask = template.cells.joint_mask(cells)
    assert mask.sum(-1).unique().numel() > 2  # cells of several arm counts
    for i in range(6):
        own = TanhNormal(dist.loc[i][mask[i]], dist.scale[i][mask[i]], low=-1.0, high=1.0)
        expected = own.log_prob(action[i][mask[i]]) + 1.0 * (~mask[i]).sum()
        torch.testing.assert_close(log_prob[i], expected, atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(dist.log_prob(action), log_prob, atol=1e-4, rtol=1e-4)
    # the alpha loss is -log_alpha (log_prob + target): its factor is the present joints' own
    # log-density minus their count, so it vanishes at an entropy of -1 nat per present joint
    target = algo.loss_module.target_entropy
    assert float(target) == -template.dof
    own = torch.stack(
        [TanhNormal(dist.loc[i][m], dist.scale[i][m]).log_prob(action[i][m]) for i, m in enumerate(mask)]
    )
    torch.testing.assert_close(log_prob + target, own - mask.sum(-1), atol=1e-4, rtol=1e-4)
