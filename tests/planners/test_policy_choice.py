"""Where the learned planner's choices matter: validation in an outside layout's own scene,
the shortest valid candidate (not the first), and a shortcut that strictly shortens.

Every rollout here is deterministic (scripted actors, ``noise_std=0``, one attempt), or the
candidates are built by hand and handed to the planner's selection, so no test depends on
the random draws of sampled rollouts."""

import copy
import math

import numpy as np
import pytest
import torch
import yaml
from tensordict.nn import TensorDictModule
from torch import nn

from mammrl.envs import EnvConfig
from mammrl.paths import conf_dir
from mammrl.planners import PolicyPlanner, path_cost, validate_paths
from mammrl.scene import load_scene, parse_scene_spec
from tests.planners.test_policy import StraightLine

HOME = [0.0, -math.pi / 2, math.pi / 2]
E6 = np.eye(6)[5]  # arm 2's last joint: moving it alone stays clear of the bar for small moves


def scripted(scene, module, **options):
    """A planner whose actor is ``module`` (q, goal) -> action, in a noise-free MDP."""
    cfg = EnvConfig.from_file(noise_std=0.0)
    actor = TensorDictModule(module, in_keys=["observation", "desired_goal"], out_keys=["action"])
    return PolicyPlanner(actor, scene, cfg, **options)


def straight_planner(scene, **options):
    return scripted(scene, StraightLine(EnvConfig.from_file().alpha), **options)


@pytest.fixture(scope="module")
def dual_arm():
    return load_scene("dual_arm")


# ---------------------------------------------------------------- outside layouts (mutation 3)


@pytest.fixture(scope="module")
def crate_scene():
    """dual_arm_layouts' arms and floor with one randomised crate, whose every in-distribution
    place is out of both arms' reach: the batched checks cull every arm-crate pair."""
    raw = copy.deepcopy(yaml.safe_load((conf_dir() / "scene" / "dual_arm_layouts.yaml").read_text()))
    floor = next(o for o in raw["obstacles"] if o["name"] == "floor")
    crate = {
        "name": "crate",
        "center": [0.25, 1.0, 0.21],
        "size": [0.04, 0.04, 0.04],
        "rpy": [0.0, 0.0, 0.0],
        "random": {"x": [0.2, 0.3], "z": [0.15, 0.25]},
    }
    raw.update(name="crate_far", obstacles=[crate, floor])
    return load_scene(parse_scene_spec(raw, "crate_far.yaml"))


def test_a_path_in_an_outside_layout_is_validated_in_that_layouts_own_scene(crate_scene):
    """Arm 1 swings its base through yaw 0 in the HOME posture. Layout 1 puts the crate on
    its gripper's way there (outside the distribution, which keeps the crate out of reach):
    the batched checks, which never test a culled pair, pass the straight path, but the
    layout's own fixed scene finds the gripper in the crate, so the planner must fail it.
    Layout 0 (nominal) and layout 2 (outside, the crate higher up but still out of reach)
    keep their straight paths."""
    scene = crate_scene
    crate = scene.layout_boxes[0]
    assert not [p for p in scene.live_pairs if crate in p]  # every arm-crate pair is culled
    nominal = scene.layouts.nominal
    on_the_way = nominal.copy()
    on_the_way[0, 0:3] = (0.221, 0.0, 0.21)  # arm 1's gripper centre at HOME
    harmless = nominal.copy()
    harmless[0, 2] = 0.5  # z beyond [0.15, 0.25], still at y = 1 m
    lay = torch.tensor(np.stack([nominal, on_the_way, harmless]))
    start = np.array([[-0.6] + HOME[1:] + HOME] * 3)
    goal = np.array([[0.6] + HOME[1:] + HOME] * 3)
    straight = [np.stack([s, g]) for s, g in zip(start, goal, strict=True)]

    # the premise, checked independently: the batched checks pass every straight path, while
    # each layout's own scene (every pair of it tested where it can touch) fails layout 1's
    assert validate_paths(scene, straight, 0.01, lay).tolist() == [True, True, True]
    own = [scene.with_obstacles(lay[i]) for i in range(3)]
    assert [bool(validate_paths(own[i], [straight[i]], 0.01)[0]) for i in range(3)] == [True, False, True]
    assert own[1].is_valid(torch.tensor(np.concatenate([start[1:2], goal[1:2]]))).all()  # free ends
    mid = torch.tensor([HOME + HOME])
    assert scene.colliding_pairs(mid, lay[1:2]) == [[("arm1/gripper", "crate")]]  # the every-pair test
    assert not bool(scene.in_collision(mid, lay[1:2])[0])  # the batched check misses it

    res = straight_planner(scene).plan(start, goal, obstacles=lay, allow_outside=True)
    assert res.outside.tolist() == [False, True, True]
    assert res.success.tolist() == [True, False, True], res.reason
    assert res.paths[1] is None and np.isinf(res.cost[1])
    assert res.reason[1] == "path failed validation at spacing 0.01 rad"
    for i in (0, 2):
        np.testing.assert_array_equal(res.paths[i][0], start[i])
        np.testing.assert_array_equal(res.paths[i][-1], goal[i])
        assert res.cost[i] == pytest.approx(1.2, rel=1e-6)  # the straight segment's length
        assert validate_paths(own[i], [res.paths[i]], 0.01)[0]


# ---------------------------------------------------------- the shortest valid one (mutation 4)

S = np.array([-0.5] + HOME[1:] + HOME)
G = np.array([0.25] + HOME[1:] + HOME)  # arm 1 turns towards the bar, stopping short of it


def detour(d: float, start=S, goal=G) -> np.ndarray:
    """start, the midpoint lifted by d in joint 6, goal."""
    return np.stack([start, (start + goal) / 2 + d * E6, goal])


INTO_BAR = np.stack([S, np.array([0.4] + HOME[1:] + HOME), G])  # overshoots into the bar


def test_the_shortest_valid_candidate_is_chosen_not_the_first(dual_arm):
    """Per query, candidates built by hand; the expected choice is computed here from every
    candidate's own validity and length: the shortest valid one, wherever it stands."""
    candidates = [
        # the shortest (1.05) is invalid, the next (1.17, third) valid: not the first (1.42)
        [detour(0.6), INTO_BAR, detour(0.45), detour(0.8)],
        # the straight segment, last and shortest
        [detour(0.45), detour(0.3), np.stack([S, G])],
        # the first is the shortest valid one
        [detour(0.3), detour(0.6)],
        [INTO_BAR],  # none valid
        [],  # no rollout reached the goal
    ]
    planner = straight_planner(dual_arm)
    expected = []
    for cands in candidates:
        ok = validate_paths(dual_arm, cands, 0.01) if cands else np.zeros(0, bool)
        cost = np.array([np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in cands])
        expected.append(int(np.argmin(np.where(ok, cost, np.inf))) if ok.any() else None)
    assert expected == [2, 2, 0, None, None]  # the queries are what their comments say
    assert path_cost(INTO_BAR) < path_cost(detour(0.45)) < path_cost(detour(0.6))

    valid = planner._validate_shortest(candidates)
    # validation stops at the first valid candidate in order of length: only the choice is True
    assert valid == [[j == e for j in range(len(c))] for c, e in zip(candidates, expected, strict=True)]
    paths, reason = planner._select(candidates, valid)
    for i, e in enumerate(expected):
        if e is None:
            assert paths[i] is None
        else:
            np.testing.assert_array_equal(paths[i], candidates[i][e])
            assert reason[i] == ""
    assert reason[3] == "path failed validation at spacing 0.01 rad"
    assert reason[4] == "goal not reached in 100 steps"


# ------------------------------------------------------------- a shortcut that shortens (mutation 4)


class Detour(nn.Module):
    """Heads for the goal lifted by ``lift`` rad in joint 6 until the other joints are within
    ``near`` rad of the goal's, then straight for the goal: a bent path whose chord is free."""

    def __init__(self, alpha: float, lift: float = 0.5, near: float = 0.3):
        super().__init__()
        self.alpha, self.lift, self.near = alpha, lift, near

    def forward(self, q, goal):
        far = torch.linalg.vector_norm(goal[..., :5] - q[..., :5], dim=-1) > self.near
        aim = goal.clone()
        aim[..., 5] = aim[..., 5] + self.lift * far
        return (aim - q) / self.alpha


def test_shorten_strictly_shortens_a_detour_to_its_free_chord(dual_arm):
    """A detour whose straight chord is free: the greedy shortcut keeps only the ends."""
    path = np.stack([S, S + (G - S) / 3 + 0.3 * E6, S + 2 * (G - S) / 3 + 0.4 * E6, G])
    assert validate_paths(dual_arm, [path, np.stack([S, G])], 0.01).all()
    short = straight_planner(dual_arm, shortcut=True)._shorten(path)
    np.testing.assert_array_equal(short, np.stack([S, G]))
    assert path_cost(short) == pytest.approx(float(np.linalg.norm(G - S)))
    assert path_cost(short) < path_cost(path) - 0.1
    # around the bar: a detour with a needless corner keeps its way round, one corner fewer
    goal = np.array([1.2] + HOME[1:] + HOME)  # beyond the bar: the chord is blocked
    around = np.stack([S, [-0.2, -1.9, 1.2] + HOME, [0.4, -2.2, 1.0] + HOME, [0.9, -1.9, 1.2] + HOME, goal])
    assert validate_paths(dual_arm, [around], 0.01)[0]
    assert not validate_paths(dual_arm, [np.stack([S, goal])], 0.01)[0]
    cut = straight_planner(dual_arm, shortcut=True)._shorten(around)
    assert validate_paths(dual_arm, [cut], 0.01)[0] and path_cost(cut) < path_cost(around) - 1e-3
    assert len(cut) > 2 and all(any(np.array_equal(p, w) for w in around) for p in cut)
    np.testing.assert_array_equal(straight_planner(dual_arm)._shorten(around), around)  # shortcut off


def test_the_plan_with_shortcut_is_the_plain_plans_path_strictly_shortened(dual_arm):
    """The scripted detour planned twice, deterministically: with ``shortcut`` the path is
    the plain path's ends (its chord is free), strictly shorter."""
    alpha = EnvConfig.from_file().alpha
    plain = scripted(dual_arm, Detour(alpha)).plan(S, G)
    short = scripted(dual_arm, Detour(alpha), shortcut=True).plan(S, G)
    assert plain.success[0] and short.success[0], (plain.reason, short.reason)
    bent = plain.paths[0]
    assert len(bent) > 3 and np.abs(bent[:, 5] - S[5]).max() > 0.3  # it did lift joint 6
    assert plain.cost[0] == pytest.approx(path_cost(bent))
    np.testing.assert_array_equal(short.paths[0], np.stack([S, G]))
    assert short.cost[0] == pytest.approx(float(np.linalg.norm(G - S)))
    assert short.cost[0] < plain.cost[0] - 0.1
