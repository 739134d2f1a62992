"""The config tree is the one source of defaults: the dataclasses that Python callers use
without Hydra hold the same values, and every algorithm's name is written once."""

from dataclasses import asdict, fields
from pathlib import Path

import pytest
import yaml

from mammrl.agents import ALGORITHMS, HERConfig, NetworkConfig
from mammrl.envs import EnvConfig
from mammrl.paths import conf_dir
from tests.training.test_train import config


def test_network_and_her_defaults_are_the_config_files():
    cfg = config(tiny=False)
    assert asdict(NetworkConfig()) == dict(cfg.network)
    assert asdict(HERConfig()) == dict(cfg.her)


@pytest.mark.parametrize("name", list(ALGORITHMS))
def test_algorithm_defaults_are_its_config_file(name):
    path = conf_dir() / "algo" / f"{name}.yaml"
    values = yaml.safe_load(path.read_text())
    assert values.pop("name") == name == ALGORITHMS[name][0].name == Path(path).stem
    cfg_cls = ALGORITHMS[name][1]
    assert set(values) == {f.name for f in fields(cfg_cls)}, (
        f"{path} must list every field of {cfg_cls.__name__}"
    )
    assert asdict(cfg_cls()) == values


def test_env_config_has_no_defaults_but_the_file():
    with pytest.raises(TypeError):
        EnvConfig()  # the constants come from conf/env/paper.yaml only
    with pytest.raises(ValueError, match=r"env config is missing \['max_steps'\]"):
        EnvConfig.from_dict(
            {"alpha": 0.3, "eta": 0.2, "noise_std": 0.0, "substeps": 5, "exact_check_step": None}
        )


def test_every_algo_file_is_an_algorithm():
    assert sorted(p.stem for p in (conf_dir() / "algo").glob("*.yaml")) == sorted(ALGORITHMS)


@pytest.mark.parametrize(
    "overrides,wall_time,target_entropy",
    [
        ([], 1800, None),  # the paper's scene keeps the paper's fixed temperature
        (["scene=triple_arm"], 1800, -1.0),  # every other scene learns it
        (["scene=hex_arm"], 3600, -1.0),  # the stretch scene's own budget
        (["scene=triple_arm", "preset=paper"], None, None),  # the paper's Table 2 on any scene
        (["scene=hex_arm", "train.max_wall_time_s=60"], 60, -1.0),  # the command line wins
    ],
)
def test_scene_and_preset_specialisations(overrides, wall_time, target_entropy):
    cfg = config(*overrides, tiny=False)
    assert cfg.train.max_wall_time_s == wall_time
    assert cfg.algo.target_entropy == target_entropy
    assert "target_entropy" not in config(*overrides, "algo=td3", tiny=False).algo
