"""The one procedure dataclass: its instances agree with the YAML the user edits."""

import pytest
from omegaconf import OmegaConf

from mammrl.paths import conf_dir
from mammrl.problem.procedure import CONFIG_KEYS, EVALUATION, PAPER, TRAINING, Procedure

CONF = conf_dir()


@pytest.mark.parametrize(
    ("procedure", "file", "section"),
    [
        (TRAINING, "config.yaml", "eval"),
        (EVALUATION, "evaluate.yaml", None),
        (PAPER, "preset/paper.yaml", "eval"),
    ],
)
def test_the_python_procedures_are_the_yaml_defaults(procedure, file, section):
    cfg = OmegaConf.load(f"{CONF}/{file}")
    cfg = cfg if section is None else cfg[section]
    given = {key: cfg.get(key, getattr(PAPER, key)) for key in CONFIG_KEYS}
    assert given == procedure.as_options(CONFIG_KEYS)


def test_a_config_section_overrides_only_what_it_sets():
    p = PAPER.with_config({"attempts": "3", "exact_moves": None, "other": 1})
    assert p == Procedure(attempts=3) and p.attempts == 3 and not p.is_paper
    assert PAPER.is_paper and not EVALUATION.is_paper
    assert Procedure(
        action_noise=0.5
    ).is_paper  # the noise acts only on samples, which one attempt never draws
    assert PAPER.as_options(["attempts", "shortcut"]) == {"attempts": 1, "shortcut": False}
    with pytest.raises(KeyError):
        PAPER.as_options(["attempt"])
