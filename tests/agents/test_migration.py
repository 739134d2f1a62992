"""Old checkpoints are brought to today's version by the migration steps, and only them."""

import copy

import pytest
import torch
import yaml
from omegaconf import OmegaConf

from mammrl.agents.checkpoint import CheckpointError, load_checkpoint, save_atomic, save_checkpoint
from mammrl.agents.migration import VERSION, migrate
from mammrl.scene.spec import conf_dir
from tests.training.test_train import config

PLANNER_KEYS = ("attempts", "final_approach", "exact_moves", "action_noise")


@pytest.fixture(scope="module")
def today() -> dict:
    """Today's resolved config of a dual_arm SAC run, as a run saves it."""
    return OmegaConf.to_container(config(), resolve=True)


def _strip_limits(node):
    if isinstance(node, dict):
        for key in ("velocity", "acceleration"):
            node.pop(key, None)
        for v in node.values():
            _strip_limits(v)
    elif isinstance(node, list):
        for v in node:
            _strip_limits(v)


def _joints(scene_cfg: dict) -> list[dict]:
    return [f["joint"] for f in scene_cfg["arm_types"]["omx3"]["frames"] if f.get("joint")]


def _version_1(today: dict) -> dict:
    """A version 1 run's config from before target_entropy, the planner keys and limits."""
    cfg = copy.deepcopy(today)
    del cfg["curriculum"]
    del cfg["algo"]["target_entropy"]
    for key in PLANNER_KEYS:
        del cfg["eval"][key]
    _strip_limits(cfg["scene"])
    return cfg


def test_a_version_1_run_gets_what_it_lacks_with_the_values_it_ran_with(today):
    state = migrate({"version": 1, "config": _version_1(today)})
    cfg = state["config"]
    assert state["version"] == VERSION == 3
    assert cfg["curriculum"] == []  # trained on its own scene alone
    assert cfg["algo"]["target_entropy"] is None  # the temperature was fixed then
    assert {k: cfg["eval"][k] for k in PLANNER_KEYS} == {
        "attempts": 1,
        "final_approach": False,
        "exact_moves": False,
        "action_noise": None,
    }
    # the shipped arm type's limits, read here from its file
    shipped = yaml.safe_load((conf_dir() / "arm_type" / "omx3.yaml").read_text())
    joints = [f["joint"] for f in shipped["frames"] if f.get("joint")]
    expected = [(j["velocity"], j["acceleration"]) for j in joints]
    got = [(j["velocity"], j["acceleration"]) for j in _joints(cfg["scene"])]
    assert got == expected == [(4.817, 5.0)] * 3


def test_what_a_version_1_run_gives_is_kept(today):
    cfg = _version_1(today)
    cfg["algo"]["target_entropy"] = -1.0
    cfg["eval"].update(attempts=4, final_approach=True)
    for joint in _joints(cfg["scene"]):
        joint["velocity"] = 2.0
    cfg = migrate({"version": 1, "config": cfg})["config"]
    assert cfg["algo"]["target_entropy"] == -1.0
    ev = cfg["eval"]
    assert (ev["attempts"], ev["final_approach"], ev["exact_moves"]) == (4, True, False)
    assert [j["velocity"] for j in _joints(cfg["scene"])] == [2.0] * 3
    assert all("acceleration" not in j for j in _joints(cfg["scene"]))  # a scene that gives limits


def test_a_scene_of_other_geometry_gets_no_shipped_limits(today):
    cfg = _version_1(today)
    cfg["scene"]["obstacles"][0]["center"][0] += 0.01  # the bar moved: not the shipped scene
    cfg = migrate({"version": 1, "config": cfg})["config"]
    assert all("velocity" not in j for j in _joints(cfg["scene"]))


def test_a_version_2_run_trained_without_a_curriculum(today):
    """A version 2 run predates ``curriculum``: it trained on its own scene alone, whatever
    today's config of its scene starts with."""
    cfg = copy.deepcopy(today)
    del cfg["curriculum"]
    state = migrate({"version": 2, "config": copy.deepcopy(cfg)})
    assert state["version"] == VERSION and state["config"] == {**cfg, "curriculum": []}


def test_a_current_checkpoint_is_not_migrated(tmp_path, today):
    cfg = _version_1(today)
    save_checkpoint(tmp_path / "new.pt", cfg, {}, {}, {})
    state = load_checkpoint(tmp_path / "new.pt")
    assert state["version"] == VERSION and state["config"] == cfg  # nothing filled in
    old = dict(state, version=1)
    save_atomic(old, tmp_path / "old.pt")
    assert load_checkpoint(tmp_path / "old.pt")["config"]["eval"]["attempts"] == 1


@pytest.mark.parametrize("version", [0, 4, "1", None])
def test_an_unknown_version_is_a_clear_error(tmp_path, version):
    state = {"format": "mammrl-checkpoint", "version": version, "config": {}, "algorithm": {}, "counters": {}}
    torch.save(state, tmp_path / "x.pt")
    message = rf"x.pt has format version {version!r}; this mammrl reads versions 1 to 3$"
    with pytest.raises(CheckpointError, match=message):
        load_checkpoint(tmp_path / "x.pt")
