"""python -m mammrl.bench workcells: a family's weights zero-shot on shipped cells and held-out
cells, against RRT-Connect, on tiny counts."""

import pytest
import torch
from omegaconf import OmegaConf

from mammrl.agents.checkpoint import build_algorithm, save_checkpoint
from tests.training.test_train import config


@pytest.fixture(scope="module")
def family_run(tmp_path_factory):
    """An untrained family checkpoint: the table's numbers are then RRT-Connect's and the
    fallback's, which the test can check."""
    cfg = OmegaConf.to_container(
        config("scene=workcells", "network.arm_embed=16", "network.attention_heads=2"), resolve=True
    )
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("family") / "family.pt"
    save_checkpoint(path, cfg, build_algorithm(cfg, "cpu")[0].state_dict(), {}, {})
    return path


def test_the_table_has_each_scene_and_arm_count_and_the_fallback_completes_the_network(family_run, capsys):
    from mammrl.bench.workcells import run

    pytest.importorskip("ompl")
    figures = run(family_run, scenes=("triple_arm",), queries=4, cells=3, per_cell=2)
    out = capsys.readouterr().out
    assert "| held-out cells (3) | all | 6 | learned + fallback |" in out
    assert "| triple_arm | all | 4 | rrt_connect |" in out and " arms | " in out
    for scene in ("held-out cells (3)", "triple_arm"):
        alone, full = (
            figures[f"{scene}/learned alone/success"],
            figures[f"{scene}/learned + fallback/success"],
        )
        assert full >= alone and figures[f"{scene}/rrt_connect/success"] > 0.5


def test_a_run_of_one_cell_or_a_bad_count_is_refused(tmp_path, tiny_run):
    from mammrl.bench.workcells import main

    with pytest.raises(ValueError, match=r"--cells 0 is invalid; expected an integer >= 1"):
        main(["--run", str(tmp_path), "--cells", "0"])
    with pytest.raises(ValueError, match=r"trained on scene 'dual_arm', not a family of cells"):
        main(["--run", str(tiny_run), "--queries", "2"])


def test_a_layout_scene_is_planned_layout_by_layout_each_as_its_own_cell(family_run, capsys):
    """dual_arm_layouts is a member layout by layout: its queries (10 per held-out layout) are
    planned in each layout's fixed cell, not refused as a scene whose boxes are drawn."""
    from mammrl.bench.workcells import run

    pytest.importorskip("ompl")
    figures = run(family_run, scenes=("dual_arm_layouts",), queries=10, cells=1, per_cell=1)
    out = capsys.readouterr().out
    assert "| dual_arm_layouts (1 layouts) | all | 10 | rrt_connect |" in out
    assert (
        figures["dual_arm_layouts/learned + fallback/success"]
        >= figures["dual_arm_layouts/learned alone/success"]
    )
    assert figures["dual_arm_layouts/rrt_connect/success"] > 0.5
    with pytest.raises(ValueError, match="queries=15 is invalid on dual_arm_layouts"):
        run(family_run, scenes=("dual_arm_layouts",), queries=15, cells=1, per_cell=1)


def test_a_scenes_own_run_is_planned_on_the_same_queries(family_run, tiny_run, capsys):
    """--own dual_arm=RUN: the run trained on that cell alone gets a row of its own (success,
    cost, time) on the same queries; a run of another cell, a layout scene or a malformed item
    is refused, naming it."""
    from mammrl.bench.workcells import main, run

    pytest.importorskip("ompl")
    figures = run(
        family_run, scenes=("dual_arm",), queries=4, cells=1, per_cell=2, own={"dual_arm": tiny_run}
    )
    out = capsys.readouterr().out
    assert "| dual_arm | all | 4 | own run |" in out
    assert 0 <= figures["dual_arm/own run/success"] <= 1 and figures["dual_arm/own run/median_ms"] > 0
    assert figures["dual_arm/own run alone/success"] <= figures["dual_arm/own run/success"]
    with pytest.raises(ValueError, match=r"trained on scene 'dual_arm', not 'triple_arm'"):
        run(family_run, scenes=("triple_arm",), queries=2, cells=1, per_cell=1, own={"triple_arm": tiny_run})
    with pytest.raises(
        ValueError, match=r"--own dual_arm_layouts=\.\.\.: expected one of the benchmarked fixed"
    ):
        run(
            family_run,
            scenes=("dual_arm_layouts",),
            queries=10,
            cells=1,
            per_cell=1,
            own={"dual_arm_layouts": "x"},
        )
    with pytest.raises(ValueError, match=r"--own 'dual_arm': expected SCENE=RUN"):
        main(["--run", str(family_run), "--own", "dual_arm"])
