"""The one procedure dataclass: its instances agree with the YAML the user edits."""

import pytest
from omegaconf import OmegaConf

from mammrl.paths import conf_dir
from mammrl.problem.procedure import CONFIG_KEYS, PAPER, Procedure, configured

CONF = conf_dir()


def test_the_paper_procedure_is_the_paper_presets():
    cfg = OmegaConf.load(f"{CONF}/preset/paper.yaml")["eval"]
    assert {key: cfg.get(key, getattr(PAPER, key)) for key in CONFIG_KEYS} == PAPER.as_options(CONFIG_KEYS)


def test_the_configured_procedures_are_read_from_the_yaml(tmp_path, monkeypatch):
    """What a shipped file sets, and after an edit of it the edited values."""
    fast = {"lazy_attempts": True, "give_up": 10, "final_approach": True, "exact_moves": True}
    assert configured() == Procedure(attempts=8, fallback="rrt_connect", **fast)
    assert configured("config.yaml", "eval") == Procedure(attempts=4, **fast)
    import shutil

    shutil.copytree(CONF, tmp_path / "conf")
    text = (tmp_path / "conf" / "evaluate.yaml").read_text()
    assert text.count("attempts: 8") == 1
    (tmp_path / "conf" / "evaluate.yaml").write_text(text.replace("attempts: 8", "attempts: 2"))
    monkeypatch.setenv("MAMMRL_CONF_DIR", str(tmp_path / "conf"))
    assert configured().attempts == 2


def test_a_config_section_overrides_only_what_it_sets():
    p = PAPER.with_config({"attempts": "3", "exact_moves": None, "other": 1})
    assert p == Procedure(attempts=3) and p.attempts == 3 and not p.is_paper
    assert PAPER.is_paper and not configured().is_paper
    assert Procedure(
        action_noise=0.5
    ).is_paper  # the noise acts only on samples, which one attempt never draws
    assert PAPER.as_options(["attempts", "shortcut"]) == {"attempts": 1, "shortcut": False}
    with pytest.raises(KeyError):
        PAPER.as_options(["attempt"])
