"""Device-agnostic code paths, exercised on CPU: with torch's default device set to "meta",
every tensor that mammrl creates without the device it was given has no data, and the
computation fails. Each public entry point gets device="cpu" explicitly."""

import pytest
import torch

from mammrl.agents import HERConfig, HindsightReplay
from mammrl.envs import Stream, make_env, make_query_set, stream_generator
from mammrl.planners import PRMPlanner
from mammrl.problem.sampling import sample_queries
from mammrl.scene import load_scene
from tests.conftest import SCENES

CPU = torch.device("cpu")


@pytest.fixture
def meta_default():
    torch.set_default_device("meta")
    yield
    torch.set_default_device(None)


@pytest.mark.parametrize("name", SCENES)
def test_scene_queries_and_env_stay_on_the_given_device(name, meta_default):
    scene = load_scene(name, device="cpu")
    q = scene.sample_uniform(16, stream_generator(0, Stream.TRAIN, device="cpu"))
    assert q.device == CPU
    assert scene.is_valid(q).device == CPU and scene.segment_valid(q, q.flip(0), 0.05).device == CPU
    start, goal = sample_queries(scene, 4, stream_generator(0, Stream.EVAL, device="cpu"), 0.07)
    assert start.device == goal.device == CPU and scene.is_valid(torch.cat([start, goal])).all()
    qs = make_query_set(scene, 4, seed=0, min_distance=0.07)
    assert qs.start.device == CPU
    env = make_env(scene, num_envs=4, device="cpu", seed=0, max_steps=5)
    td = env.reset()
    for _ in range(6):  # past max_steps: the truncation and auto-reset paths run too
        td = env.step(td.set("action", torch.full((4, scene.dof), 0.3, device="cpu")))
        assert td["next", "observation"].device == CPU and td["next", "reward"].device == CPU
        td = td["next"].select("observation", "achieved_goal", "desired_goal")


def test_replay_and_prm_stay_on_the_given_device(meta_default):
    scene = load_scene("dual_arm", device="cpu")
    env = make_env(scene, num_envs=4, device="cpu", seed=0, max_steps=5)
    her = HindsightReplay(
        4,
        5,
        env.goal_tolerance,
        1000,
        8,
        HERConfig("future", 2),
        device="cpu",
        generator=torch.Generator(device="cpu").manual_seed(0),
    )
    steps, td = [], env.reset().select("observation", "achieved_goal", "desired_goal")
    for _ in range(10):
        td = env.step(td.set("action", torch.full((4, scene.dof), -0.2, device="cpu")))
        steps.append(td.clone())
        td = td["next"].select("observation", "achieved_goal", "desired_goal")
    her.extend(torch.stack(steps, dim=1))
    batch = her.sample()
    assert len(her) > 0 and batch["observation"].device == CPU and batch["next", "reward"].device == CPU
    qs = make_query_set(scene, 3, seed=0, min_distance=0.07)
    result = PRMPlanner(scene, cache_dir=None, n_samples=200, k=5).plan(qs.start, qs.goal)
    assert result.success.shape == (3,)
