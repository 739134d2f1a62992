"""The compiled planner (``rollout="compiled"``) against the TorchRL environment's rollout."""

import numpy as np
import pytest
import torch

from mammrl.envs import EnvConfig, make_query_set
from mammrl.planners import PolicyPlanner, validate_paths
from mammrl.planners.compiled import compile_policy
from mammrl.planners.policy import _PlainPolicy
from mammrl.scene import load_scene
from tests.planners.test_policy import HOME, noisy_straight_actor, straight_mlp_actor, straight_weights

EVALUATION = {"attempts": 4, "final_approach": True, "exact_moves": True}


def straight_td3_mlp(scene, seed=0):
    """TD3's actor (an MLP, then tanh) with weights that head for the goal through ReLU pairs,
    plus small random weights everywhere (as ``straight_mlp_actor``)."""
    from mammrl.agents.networks import NetworkConfig, make_deterministic_actor
    from mammrl.envs import MAMEnv

    actor = make_deterministic_actor(scene, 0.3813, NetworkConfig(), MAMEnv(scene, 1).action_spec)
    return straight_weights(actor, scene.dof, seed)


def straight_arms_actor(scene, seed=0, layers=1, obstacles=False):
    """SAC's actor over the arm-attention network (``network.arch=arms``), set to head for the
    goal: each arm's token carries its joints' (goal - q) / alpha, the encoder passes it on
    through ReLU pairs, the head reads it back as loc; small random weights everywhere else,
    so that the attention blocks change every output; with ``obstacles`` it also reads the
    cell's boxes as tokens, their encoder's weights large enough to steer the arms."""
    from mammrl.agents.networks import NetworkConfig, make_stochastic_actor
    from mammrl.envs import MAMEnv

    cfg = NetworkConfig(
        arch="arms",
        actor=[32],
        arm_embed=16,
        attention_layers=layers,
        attention_heads=2,
        obstacle_tokens=obstacles,
    )
    actor = make_stochastic_actor(scene, 0.3813, cfg, MAMEnv(scene, 1).action_spec)
    net = actor.module[0].module.body
    n, g = net.joints, torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in actor.modules():
            if isinstance(m, torch.nn.Linear):
                m.weight.copy_(0.02 * torch.randn(m.weight.shape, generator=g) / m.weight.shape[1] ** 0.5)
                m.bias.zero_()
        first, second = net.encoder[0], net.encoder[2]
        eye = torch.eye(n)
        first.weight[:n, 2 * n : 3 * n] += eye  # the token's third feature: delta
        first.weight[n : 2 * n, 2 * n : 3 * n] -= eye
        second.weight[:n, :n] += eye
        second.weight[:n, n : 2 * n] -= eye
        net.head.weight[:n, :n] += eye
        net.head.bias[n:] = -1.0  # the scale's pre-activation
        if obstacles:
            for m in net.box_encoder.modules():
                if isinstance(m, torch.nn.Linear):
                    m.weight.mul_(50.0)
    return actor


def same_paths(a, b, atol=1e-5):
    """The same success, and the same paths to float32 rounding (the network's sums run in
    another order than torch's BLAS)."""
    assert a.success.tolist() == b.success.tolist()
    for x, y in zip(a.paths, b.paths, strict=True):
        assert (x is None) == (y is None)
        if x is not None:
            assert x.shape == y.shape and np.allclose(x, y, atol=atol, rtol=0)


def compare(scene, actor, noise_std, options, queries=40, seed=5, obstacles=None, starts=None):
    cfg = EnvConfig.from_file(noise_std=noise_std)
    qs = make_query_set(scene, queries, seed=seed, min_distance=cfg.goal_tolerance)
    lay = getattr(qs, "obstacles", None) if obstacles is None else obstacles
    compiled = PolicyPlanner(actor, scene, cfg, rollout="compiled", **options)
    assert compiled._compiled_policy() is not None  # the kernel plans, not the fallback rollout
    got = compiled.plan(qs.start, qs.goal, lay)
    env = PolicyPlanner(actor, scene, cfg, rollout="env", **options).plan(qs.start, qs.goal, lay)
    same_paths(got, env)
    assert 0 < got.success.mean() < 1  # obstacles block some of the straight lines
    return got


@pytest.fixture(scope="module")
def scene():
    return load_scene("dual_arm")


@pytest.mark.parametrize("noise_std", [0.0, 0.002])
@pytest.mark.parametrize("kind", ["sac", "td3"])
@pytest.mark.parametrize("procedure", ["paper", "evaluation"])
def test_compiled_planner_plans_the_env_rollouts_paths(scene, noise_std, kind, procedure):
    """The same moves refused, the same noise, the same samples while stuck (SAC sampling its
    own distribution, TD3 its fixed noise), the same choice of the shortest valid path."""
    actor = straight_mlp_actor(scene) if kind == "sac" else straight_td3_mlp(scene)
    compare(scene, actor, noise_std, {"attempts": 1} if procedure == "paper" else EVALUATION)


@pytest.mark.parametrize(
    ("name", "noise_std", "procedure"),
    [("triple_arm", 0.002, "paper"), ("triple_arm", 0.0, "evaluation"), ("quad_arm", 0.002, "evaluation")],
)
def test_compiled_planner_on_more_arms(name, noise_std, procedure):
    """Every arm count: the same paths on three arms (9-D) and four (12-D)."""
    options = {"attempts": 1} if procedure == "paper" else {**EVALUATION, "action_noise": 0.5}
    compare(load_scene(name), straight_mlp_actor(load_scene(name)), noise_std, options, queries=24)


@pytest.mark.parametrize(
    ("name", "noise_std", "procedure", "layers"),
    [
        ("dual_arm", 0.002, "paper", 1),
        ("triple_arm", 0.0, "evaluation", 2),
        ("hex_arm", 0.002, "evaluation", 1),
    ],
)
def test_compiled_planner_computes_the_arm_network(name, noise_std, procedure, layers):
    """The arm-attention actor in the kernel: the paths of the environment's rollout with the
    torch network, from two arms to six, with one or two attention blocks."""
    scene = load_scene(name)
    actor = straight_arms_actor(scene, layers=layers)
    options = {"attempts": 1} if procedure == "paper" else {**EVALUATION, "action_noise": 0.5}
    compare(scene, actor, noise_std, options, queries=24)


@pytest.mark.parametrize(("name", "layers"), [("dual_arm", 2)])
def test_compiled_planner_reads_a_fixed_cells_boxes(name, layers):
    """The arm network that reads boxes (a family's, planning one cell) in the kernel: its
    boxes' tokens join every attention block, so the paths are the environment's rollout's,
    and without them the actor's actions would differ. Two blocks: the first also updates the
    box rows, which the second reads."""
    scene = load_scene(name)
    actor = straight_arms_actor(scene, layers=layers, obstacles=True)
    body = actor.module[0].module.body
    assert len(body.fixed_boxes) > 0
    qs = make_query_set(scene, 8, seed=1, min_distance=0.08)
    with torch.no_grad():
        boxes = body.fixed_boxes
        with_boxes = body(qs.start, qs.goal)
        body.fixed_boxes = boxes[:0]
        without = body(qs.start, qs.goal)
        body.fixed_boxes = boxes
    assert (with_boxes - without).abs().max() > 1e-4  # ten times the paths' tolerance
    options = {**EVALUATION, "action_noise": 0.5}
    compare(scene, actor, 0.002, options, queries=24)


def test_a_compiled_planner_re_encodes_the_boxes_after_a_training_update():
    """A training run keeps one planner for its evaluations: once the box encoder is updated
    in place, the kernel plans with the new box tokens (the environment's rollout reads the
    torch network as it is)."""
    scene = load_scene("dual_arm")
    actor = straight_arms_actor(scene, obstacles=True)
    body = actor.module[0].module.body
    cfg = EnvConfig.from_file(noise_std=0.002)
    qs = make_query_set(scene, 24, seed=5, min_distance=cfg.goal_tolerance)
    options = {**EVALUATION, "action_noise": 0.5}
    compiled = PolicyPlanner(actor, scene, cfg, rollout="compiled", **options)
    before = compiled.plan(qs.start, qs.goal)
    with torch.no_grad():  # as an optimiser's step does
        for m in body.box_encoder.modules():
            if isinstance(m, torch.nn.Linear):
                m.weight.mul_(-1.5)
    after = compiled.plan(qs.start, qs.goal)
    same_paths(after, PolicyPlanner(actor, scene, cfg, rollout="env", **options).plan(qs.start, qs.goal))
    assert any(
        (a is None) != (b is None)
        or (a is not None and (a.shape != b.shape or not np.allclose(a, b, atol=1e-5)))
        for a, b in zip(before.paths, after.paths, strict=True)
    )


def test_compiled_planner_in_layouts_reads_each_querys_layout():
    """On a scene with randomised obstacles the network reads each query's layout and every
    move is checked in it: the same paths as the environment's rollout in those layouts."""
    scene = load_scene("dual_arm_layouts")
    qs = make_query_set(scene, 30, seed=2, min_distance=0.08)
    assert qs.obstacles is not None and len(torch.unique(qs.obstacles, dim=0)) > 1
    compare(scene, straight_mlp_actor(scene), 0.002, {**EVALUATION, "action_noise": 0.5}, queries=30, seed=2)


def test_a_goal_at_its_start_is_the_straight_segment_in_the_kernel(scene):
    """The kernel applies the goal test before the first step: a goal within eta * alpha of its
    start is the two-point path from exactly the start to exactly the goal (as the environment's
    rollout plans it), beside queries that need steps in the same batch."""
    cfg = EnvConfig.from_file(noise_std=0.002)
    qs = make_query_set(scene, 8, seed=3, min_distance=cfg.goal_tolerance)
    start = qs.start.double()
    goal = qs.goal.double().clone()
    goal[::2] = start[::2] + 0.9 * cfg.goal_tolerance / scene.dof**0.5  # within the tolerance
    assert scene.is_valid(goal).all()
    options = {**EVALUATION, "final_approach": False}  # a first step would move away from the goal
    got = PolicyPlanner(straight_mlp_actor(scene), scene, cfg, rollout="compiled", **options).plan(
        start, goal
    )
    env = PolicyPlanner(straight_mlp_actor(scene), scene, cfg, rollout="env", **options).plan(start, goal)
    same_paths(got, env)
    for i in range(0, 8, 2):
        assert got.success[i] and np.array_equal(got.paths[i], np.stack([start[i].numpy(), goal[i].numpy()]))
    assert any(len(got.paths[i]) > 2 for i in range(1, 8, 2) if got.success[i])


def test_a_goal_at_its_start_behind_an_obstacle_fails_validation(scene):
    """A tolerance wide enough to hold the goal across the bar at the start: the kernel's straight
    segment fails the certified check, a failure with the validation's reason, as in the env."""
    cfg = EnvConfig.from_file(noise_std=0.0, alpha=2.2, eta=1.0)
    start, goal = [[-0.5] + HOME[1:] + HOME], [[1.6] + HOME[1:] + HOME]
    got = PolicyPlanner(straight_mlp_actor(scene), scene, cfg, rollout="compiled", **EVALUATION)
    res = got.plan(start, goal)
    assert not res.success[0] and "failed validation" in res.reason[0]
    env = PolicyPlanner(straight_mlp_actor(scene), scene, cfg, rollout="env", **EVALUATION).plan(start, goal)
    assert res.reason == env.reason


def test_shortcut_paths_are_valid_and_never_longer(scene):
    """The kernel skips the checks the rollout already made (exact moves certify each segment
    at validate_step); every path it returns still passes the full validation, and its
    shortcut never lengthens the path."""
    cfg = EnvConfig.from_file()
    qs = make_query_set(scene, 60, seed=8, min_distance=cfg.goal_tolerance)
    actor = straight_mlp_actor(scene)
    raw = PolicyPlanner(actor, scene, cfg, rollout="compiled", **EVALUATION).plan(qs.start, qs.goal)
    short = PolicyPlanner(actor, scene, cfg, rollout="compiled", shortcut=True, **EVALUATION)
    res = short.plan(qs.start, qs.goal)
    assert res.success.tolist() == raw.success.tolist() and res.success.sum() > 20
    assert validate_paths(scene, res.paths, 0.01).tolist() == res.success.tolist()
    ok = res.success
    assert np.all(res.cost[ok] <= raw.cost[ok] + 1e-12) and np.any(res.cost[ok] < raw.cost[ok] - 1e-3)
    fast = PolicyPlanner(actor, scene, cfg, rollout="fast", shortcut=True, **EVALUATION).plan(
        qs.start, qs.goal
    )
    same_paths(res, fast)  # the same greedy rule as the reference planner's shortcut


def test_a_batch_split_over_threads_gives_every_query_its_own_answer(scene):
    """Threads plan parts of a batch: the answers do not depend on how many, nor on the batch."""
    cfg = EnvConfig.from_file()
    qs = make_query_set(scene, 24, seed=4, min_distance=cfg.goal_tolerance)
    p = PolicyPlanner(straight_mlp_actor(scene), scene, cfg, **EVALUATION, action_noise=0.5)
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        one = p.plan(qs.start, qs.goal)
        torch.set_num_threads(3)
        three = p.plan(qs.start, qs.goal)
    finally:
        torch.set_num_threads(threads)
    same_paths(one, three, atol=0)
    alone = [p.plan(qs.start[i], qs.goal[i]) for i in (0, 7, 23)]
    for i, r in zip((0, 7, 23), alone, strict=True):
        assert r.success[0] == one.success[i]
        assert (r.paths[0] is None and one.paths[i] is None) or np.array_equal(r.paths[0], one.paths[i])


def test_weights_updated_in_place_are_the_ones_planned_with(scene):
    """Training evaluates with one planner while its optimiser updates the actor in place: every
    plan uses the weights as they are then, not a copy taken at the first plan."""
    cfg = EnvConfig.from_file()
    qs = make_query_set(scene, 16, seed=6, min_distance=cfg.goal_tolerance)
    actor = straight_mlp_actor(scene)
    planner = PolicyPlanner(actor, scene, cfg, **EVALUATION)
    before = planner.plan(qs.start, qs.goal)
    with torch.no_grad():
        for p in actor.parameters():
            p.mul_(0.5)  # a step that changes every output
    after = planner.plan(qs.start, qs.goal)
    same_paths(after, PolicyPlanner(actor, scene, cfg, **EVALUATION).plan(qs.start, qs.goal), atol=0)
    assert any(
        (a is None) != (b is None) or (a is not None and not np.array_equal(a, b))
        for a, b in zip(before.paths, after.paths, strict=True)
    )


def test_an_actor_the_kernel_does_not_compute_plans_by_the_fast_rollout(scene):
    """Not an MLP: compile_policy declines, and the planner plans as rollout="fast" would."""
    actor = noisy_straight_actor(0.5)
    assert compile_policy(_PlainPolicy(actor)) is None
    assert compile_policy(_PlainPolicy(straight_mlp_actor(scene))) is not None
    arms = straight_arms_actor(scene)
    assert compile_policy(_PlainPolicy(arms)) is not None
    assert compile_policy(_PlainPolicy(arms.double())) is None  # float64 weights: declined, not an error
    cfg = EnvConfig.from_file()
    qs = make_query_set(scene, 16, seed=3, min_distance=cfg.goal_tolerance)
    got = PolicyPlanner(actor, scene, cfg, rollout="compiled", **EVALUATION).plan(qs.start, qs.goal)
    fast = PolicyPlanner(actor, scene, cfg, rollout="fast", **EVALUATION).plan(qs.start, qs.goal)
    same_paths(got, fast, atol=0)


@pytest.mark.parametrize("rollout", ["compiled", "fast", "env"])
def test_lazy_attempts_take_the_first_valid_path(scene, rollout):
    """``lazy_attempts``: attempt a only where attempts 0 .. a - 1 found no valid path, so a
    query the mean solves keeps the mean's path; the others get the first valid sampled one,
    never a shorter later one. Every rollout implements the same rule."""
    cfg = EnvConfig.from_file()
    qs = make_query_set(scene, 40, seed=5, min_distance=cfg.goal_tolerance)
    actor = straight_mlp_actor(scene)
    options = {**EVALUATION, "action_noise": 0.5}
    mean = PolicyPlanner(actor, scene, cfg, rollout=rollout, attempts=1, **_but(options, "attempts"))
    lazy = PolicyPlanner(actor, scene, cfg, rollout=rollout, lazy_attempts=True, **options)
    every = PolicyPlanner(actor, scene, cfg, rollout=rollout, **options)
    m, got, best = (p.plan(qs.start, qs.goal) for p in (mean, lazy, every))
    assert got.success.tolist() == best.success.tolist()  # the same queries solved
    assert got.success.sum() > m.success.sum()  # samples save some the mean does not
    for i in np.nonzero(m.success)[0]:
        assert np.array_equal(got.paths[i], m.paths[i])
    saved = got.success & ~m.success
    assert np.all(got.cost[saved] >= best.cost[saved] - 1e-12)
    if rollout == "compiled":
        same_paths(
            got,
            PolicyPlanner(actor, scene, cfg, rollout="env", lazy_attempts=True, **options).plan(
                qs.start, qs.goal
            ),
        )


def test_a_mean_rollout_gives_up_after_give_up_steps_without_progress(scene):
    """``give_up=k``: the mean's rollout ends unreached once k steps pass without a new closest
    approach; with one attempt such a query fails (the reason says the goal was not reached),
    with more the samples take over. A rollout that keeps approaching never gives up."""
    cfg = EnvConfig.from_file(noise_std=0.0)
    qs = make_query_set(scene, 40, seed=5, min_distance=cfg.goal_tolerance)
    actor = straight_mlp_actor(scene)
    for rollout in ("compiled", "env"):
        plain = PolicyPlanner(actor, scene, cfg, rollout=rollout, **EVALUATION).plan(qs.start, qs.goal)
        eager = PolicyPlanner(actor, scene, cfg, rollout=rollout, give_up=1, **EVALUATION).plan(
            qs.start, qs.goal
        )
        same_paths(plain, eager)  # a blocked straight line never comes closer again: the same answers
    one = PolicyPlanner(actor, scene, cfg, attempts=1, give_up=1, final_approach=True, exact_moves=True)
    res = one.plan(qs.start, qs.goal)
    assert (~res.success).any() and all(
        "not reached" in r for r, ok in zip(res.reason, res.success, strict=True) if not ok
    )
    with pytest.raises(ValueError, match="give_up must be an integer >= 0"):
        PolicyPlanner(actor, scene, cfg, give_up=-1)


def test_sampled_rollouts_give_up_after_sample_give_up_steps_without_progress(scene):
    """``sample_give_up=k``: a sampled rollout ends unreached once k steps pass without a new
    closest approach, in the kernel as in the environment's and the plain-tensor rollouts. A
    sampled rollout that reaches the goal never stopped, so it is the rollout without the
    option too: a query solved with it is solved without it."""
    cfg = EnvConfig.from_file(noise_std=0.002)
    qs = make_query_set(scene, 40, seed=5, min_distance=cfg.goal_tolerance)
    actor = straight_mlp_actor(scene)
    options = {**EVALUATION, "attempts": 6, "action_noise": 0.5, "lazy_attempts": True}
    full = PolicyPlanner(actor, scene, cfg, **options).plan(qs.start, qs.goal)
    plans = {
        rollout: PolicyPlanner(actor, scene, cfg, rollout=rollout, sample_give_up=3, **options).plan(
            qs.start, qs.goal
        )
        for rollout in ("compiled", "fast", "env")
    }
    same_paths(plans["compiled"], plans["env"])
    same_paths(plans["fast"], plans["env"])
    quick = plans["compiled"]
    assert quick.success.sum() < full.success.sum()  # some sampled escapes needed more than 3 steps
    assert full.success[quick.success].all()
    with pytest.raises(ValueError, match="sample_give_up must be an integer >= 0"):
        PolicyPlanner(actor, scene, cfg, sample_give_up=-1)


def _but(options, key):
    return {k: v for k, v in options.items() if k != key}
