"""``PolicyPlanner.from_run`` builds the actor alone: the trained actor's actions, bit for
bit, without the algorithm's critics, losses or optimisers."""

import numpy as np
import pytest
import torch
import yaml
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

import mammrl.agents.checkpoint as checkpoint
from mammrl.agents.checkpoint import (
    CheckpointError,
    build_algorithm,
    checkpoint_path,
    load_algorithm_state,
    load_checkpoint,
    save_checkpoint,
)
from mammrl.paths import conf_dir
from mammrl.planners import PolicyPlanner
from mammrl.problem import make_query_set


@pytest.fixture(scope="module")
def runs(tiny_run, tmp_path_factory):
    """The tiny SAC run, and TD3 and arm-network SAC checkpoints of the same config (freshly
    initialised weights)."""
    cfg = load_checkpoint(checkpoint_path(tiny_run))["config"]
    td3_cfg = {**cfg, "algo": yaml.safe_load((conf_dir() / "algo" / "td3.yaml").read_text())}
    torch.manual_seed(7)
    td3 = build_algorithm(td3_cfg, "cpu")[0]
    path = tmp_path_factory.mktemp("td3") / "td3.pt"
    save_checkpoint(path, td3_cfg, td3.state_dict(), {}, {})
    # the arm network keeps scene buffers the actor's own state dict leaves out
    arms_cfg = {**cfg, "network": {**cfg["network"], "arch": "arms", "arm_embed": 16, "attention_heads": 2}}
    arms = build_algorithm(arms_cfg, "cpu")[0]
    save_checkpoint(path.with_name("arms.pt"), arms_cfg, arms.state_dict(), {}, {})
    return {"sac": tiny_run, "td3": path, "arms": path.with_name("arms.pt")}


def _full_actor(run):
    """The actor as the whole algorithm restores it: build_algorithm + load_algorithm_state."""
    state = load_checkpoint(checkpoint_path(run))
    algo, scene, env_cfg = build_algorithm(state["config"], "cpu")
    load_algorithm_state(algo, state, checkpoint_path(run))
    algo.actor.eval()
    return algo.actor


@pytest.mark.parametrize("name", ["sac", "td3", "arms"])
def test_from_run_builds_the_actor_alone_with_the_trained_actions(runs, monkeypatch, name):
    run, full = runs[name], _full_actor(runs[name])

    def refuse(*args, **kwargs):
        raise AssertionError("from_run built an optimiser or a loss")

    with monkeypatch.context() as m:
        m.setattr(checkpoint, "build_algorithm", refuse)
        m.setattr(checkpoint, "make_algorithm", refuse)
        m.setattr(torch.optim, "Adam", refuse)
        planner = PolicyPlanner.from_run(run, attempts=3, action_noise=0.3)
    assert planner.actor.state_dict().keys() == full.state_dict().keys()
    qs = make_query_set(planner.scene, 24, seed=4, min_distance=planner.env_config.goal_tolerance)
    td = TensorDict({"observation": qs.start, "desired_goal": qs.goal}, [24])
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        assert torch.equal(planner.actor(td.clone())["action"], full(td.clone())["action"])
    same = PolicyPlanner(full, planner.scene, planner.env_config, **planner.options)
    a, b = planner.plan(qs.start, qs.goal), same.plan(qs.start, qs.goal)
    assert a.success.tolist() == b.success.tolist() and a.reason == b.reason
    assert all(
        (p is None and q is None) or np.array_equal(p, q) for p, q in zip(a.paths, b.paths, strict=True)
    )


def test_an_actor_that_does_not_fit_is_a_clear_error(runs, tmp_path):
    state = load_checkpoint(checkpoint_path(runs["sac"]))
    state["config"]["network"]["actor"] = [64, 64]  # the weights are [32, 32]
    save_checkpoint(tmp_path / "mismatch.pt", state["config"], state["algorithm"], {}, {})
    with pytest.raises(CheckpointError, match=r"mismatch.pt does not match the sac networks"):
        PolicyPlanner.from_run(tmp_path / "mismatch.pt")
    with pytest.raises(
        CheckpointError, match=r"do not fit these sac networks .*shape .*only network.arch=arms"
    ):
        three = yaml.safe_load((conf_dir() / "scene" / "triple_arm.yaml").read_text())
        PolicyPlanner.from_run(runs["sac"], scene=three)  # an MLP's weights fit two arms only
