"""The network input: joints scaled by their limits, the goal likewise, the move left in steps."""

import math

import torch
from torch import nn

from mammrl.agents import NetworkConfig, make_algorithm
from mammrl.agents.networks import SCENE_BUFFERS, GoalInput
from mammrl.envs import make_env
from mammrl.scene import load_scene

HOME = [0.0, -math.pi / 2, math.pi / 2]


def test_goal_input_by_hand():
    """The paper's limits (Table 1): q1 in [-140, 140], q2 in [-180, -45], q3 in [45, 150]
    degrees. HOME = (0, -90, 90) degrees scales to (0, 1/3, -1/7): q2's centre is -112.5 and
    its half-range 67.5, q3's 97.5 and 52.5."""
    scene = load_scene("dual_arm")
    alpha = 0.3813
    net = GoalInput(scene.joint_low, scene.joint_high, alpha, ["q", "goal", "delta"], nn.Identity())
    q = torch.tensor([HOME + HOME])
    goal = torch.tensor([[math.radians(140), math.radians(-180), math.radians(45)] + HOME])
    x = net(q, goal)
    home = [0.0, 1 / 3, -1 / 7]
    expected = home * 2 + [1.0, -1.0, -1.0] + home + ((goal - q) / alpha).tolist()[0]
    torch.testing.assert_close(x, torch.tensor([expected]), atol=1e-6, rtol=0)
    action = torch.full((1, 6), 0.5)
    assert torch.equal(net(q, goal, action)[:, -6:], action)  # the critic's action comes last, raw
    only = GoalInput(scene.joint_low, scene.joint_high, alpha, ["goal", "q"], nn.Identity())
    torch.testing.assert_close(only(q, goal), x[:, [*range(6, 12), *range(6)]])


def test_the_actor_sees_the_configured_features():
    """The first layer of a built actor receives exactly GoalInput's vector for its features."""
    env = make_env("dual_arm", num_envs=1)
    cfg = NetworkConfig(actor=[8], critic=[8], features=["q", "delta"])
    algo = make_algorithm("sac", env.scene, env.config.alpha, env.action_spec_unbatched, cfg)
    first = next(m for m in algo.actor.modules() if isinstance(m, nn.Linear))
    assert first.in_features == 12
    seen = []
    first.register_forward_pre_hook(lambda module, args: seen.append(args[0].detach().clone()))
    td = env.reset()
    algo.actor(td)
    q, goal = td["observation"], td["desired_goal"]
    radius = (env.scene.joint_high - env.scene.joint_low) / 2
    centre = (env.scene.joint_high + env.scene.joint_low) / 2
    torch.testing.assert_close(seen[0], torch.cat([(q - centre) / radius, (goal - q) / env.config.alpha], -1))


def test_every_buffer_of_the_networks_is_a_scene_buffer():
    """A carried learner keeps the new scene's buffers by these names (checkpoint's
    transfer_weights, continue_learner): a buffer a network registers under another name would
    be loaded from the old scene. The MLP on a moving scene, the arm network on three arms and,
    reading boxes, on a layout scene."""
    layout = {"layout_index", "layout_centre", "layout_radius", "velocity_index", "velocity_scale"}
    cases = {
        ("dual_arm_moving", "mlp"): {"centre", "radius", *layout},
        ("triple_arm", "arms"): {"base", "centre", "radius"},
        ("dual_arm_layouts", "arms"): {"base", "centre", "radius", "cell_centre", "fixed_boxes", "box_rows"},
    }
    for (scene, arch), expected in cases.items():
        env = make_env(scene, num_envs=1)
        boxes = scene == "dual_arm_layouts"
        cfg = NetworkConfig(
            actor=[8], critic=[8], arch=arch, arm_embed=16, attention_heads=2, obstacle_tokens=boxes
        )
        algo = make_algorithm("sac", env.scene, env.config.alpha, env.action_spec_unbatched, cfg)
        names = {n.rsplit(".", 1)[-1] for n, _ in algo.actor.named_buffers()}
        assert names == expected and names <= set(SCENE_BUFFERS), (scene, sorted(names))
