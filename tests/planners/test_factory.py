"""The baselines built from config sections: parameters reach the planner, typos are errors."""

import pytest
from omegaconf import OmegaConf

from mammrl.planners import PRMParams, make_prm, make_reference
from mammrl.planners.reference import ReferencePlanner
from mammrl.scene import load_scene


@pytest.fixture(scope="module")
def scene():
    return load_scene("dual_arm")


def test_make_prm_takes_a_config_section(scene, tmp_path):
    section = OmegaConf.create(
        {"enabled": True, "n_samples": 300, "k": 5, "seed": 1}
    )  # evaluate.yaml's shape
    prm = make_prm(scene, section, tmp_path)
    assert prm.params == PRMParams(n_samples=300, k=5, seed=1)
    assert prm.cache_dir == tmp_path
    assert make_prm(scene, None, None).params == PRMParams() and make_prm(scene, None, None).cache_dir is None


def test_make_reference_derives_k_from_the_samples(scene, tmp_path):
    ref = make_reference(scene, {"enabled": False, "n_samples": 400, "seed": 2}, tmp_path)
    assert isinstance(ref, ReferencePlanner)
    # PRM*'s rule k = ceil(e (1 + 1/d) ln n), by hand: e * 7/6 * ln 400 = 19.0009 -> 20
    assert ref.prm.params == PRMParams(n_samples=400, k=20, seed=2)
    assert ref.prm.cache_dir == tmp_path
    # 12-D: e * 13/12 * ln 400 = 17.64 -> 18; 35,000 samples in 18-D: e * 19/18 * 10.463 = 30.02 -> 31
    assert make_reference(load_scene("quad_arm"), {"n_samples": 400}, None).prm.params.k == 18
    assert make_reference(load_scene("hex_arm"), {"n_samples": 35_000}, None).prm.params.k == 31


@pytest.mark.parametrize(
    "factory, section, message",
    [
        (make_prm, {"n_sample": 300}, r"prm\.n_sample is unknown; expected some of \['n_samples', 'k', "),
        (
            make_reference,
            {"k": 10},
            r"reference\.k is unknown; expected some of \['n_samples', 'seed', 'edge_step', 'lazy'\]",
        ),
        (make_prm, {"n_samples": 1}, r"prm\.n_samples must be an integer >= 2, got 1"),
        (make_prm, {"k": 2.5}, r"prm\.k must be an integer >= 1, got 2\.5"),
        (make_reference, {"n_samples": 1}, r"reference\.n_samples must be an integer >= 2, got 1"),
        (make_reference, {"edge_step": 0}, r"reference\.edge_step must be > 0, got 0"),
    ],
)
def test_bad_sections_name_the_key(scene, factory, section, message):
    with pytest.raises(ValueError, match=message):
        factory(scene, section, None)
