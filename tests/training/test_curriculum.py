"""A run's curriculum: stages on other scenes first, one learner carried through them."""

import json

import pytest
import torch

from mammrl.agents.checkpoint import load_checkpoint
from mammrl.training.config import ConfigError
from mammrl.training.loop import train
from tests.training.test_train import config

ARMS = ["network.arch=arms", "network.arm_embed=16", "network.attention_heads=2"]
#: written out here, not imported: what the networks' own scene buffers must be
SCENE_BUFFERS = (
    *("base", "centre", "radius"),
    *("layout_index", "layout_centre", "layout_radius", "velocity_index", "velocity_scale"),
)


def _with_stages(*overrides, stages):
    cfg = config(*ARMS, *overrides)
    cfg.curriculum = stages
    return cfg


@pytest.fixture(scope="module")
def staged_run(tmp_path_factory):
    """A triple_arm run whose curriculum first trains two arms for 256 frames; the run's own
    64 frames make no update, so it ends holding the learner it started from."""
    run = tmp_path_factory.mktemp("staged") / "run"
    own = ["scene=triple_arm", "demos.episodes=0", "train.max_frames=64", "train.utd_ratio=0.001"]
    stage = {"scene": "dual_arm", "max_frames": 256, "overrides": ["train.utd_ratio=0.25"]}
    train(_with_stages(*own, stages=[stage]), run)
    return run


def test_the_run_continues_the_stage_learner(staged_run):
    """Weights, target networks, temperature, optimiser states and update count come from the
    stage; the scene buffers (base poses, joint ranges) and the target entropy (per action
    dimension) are the run's own scene's."""
    stage_dir = staged_run / "curriculum" / "0-dual_arm"
    stage, run = (load_checkpoint(d / "checkpoints" / "last.pt") for d in (stage_dir, staged_run))
    theirs, own = (s["algorithm"]["loss_module"] for s in (stage, run))
    assert stage["config"]["scene"]["name"] == "dual_arm" and stage["counters"]["frames"] == 256
    assert stage["config"]["train"]["max_frames"] == 256 and stage["config"]["curriculum"] == []
    assert stage["algorithm"]["num_updates"] > 0
    assert run["algorithm"]["num_updates"] == stage["algorithm"]["num_updates"]
    learned = [k for k in own if k.rsplit(".", 1)[-1] not in (*SCENE_BUFFERS, "_target_entropy")]
    assert any("target_" in k for k in learned) and "log_alpha" in learned
    assert all(torch.equal(own[k], theirs[k]) for k in learned)
    assert float(theirs["log_alpha"]) != pytest.approx(float(torch.tensor(0.2).log()))  # it learned
    assert (float(theirs["_target_entropy"]), float(own["_target_entropy"])) == (-6.0, -9.0)
    base = "actor_network_params.module.0.module.body.base"
    assert (tuple(theirs[base].shape), tuple(own[base].shape)) == ((2, 9), (3, 9))
    moments = [s["exp_avg"] for s in run["algorithm"]["optimizers"]["actor"]["state"].values()]
    expected = [s["exp_avg"] for s in stage["algorithm"]["optimizers"]["actor"]["state"].values()]
    assert moments and all(torch.equal(a, b) for a, b in zip(moments, expected, strict=True))


def test_the_stages_wall_time_counts_in_the_run(staged_run):
    stage_dir = staged_run / "curriculum" / "0-dual_arm"
    stage_s = json.loads((stage_dir / "done.json").read_text())["counters"]["elapsed_s"]
    run = json.loads((staged_run / "done.json").read_text())["counters"]
    assert run["frames"] == 64 and run["elapsed_s"] > stage_s > 0


def test_a_finished_stage_is_kept_when_the_run_starts_again(staged_run, tmp_path, monkeypatch):
    """The run started again (its own part lost): the stage is not trained again."""
    import shutil

    import mammrl.training.loop as loop

    run = shutil.copytree(staged_run, tmp_path / "run")
    (run / "done.json").unlink()
    shutil.rmtree(run / "checkpoints")
    stage_ckpt = run / "curriculum" / "0-dual_arm" / "checkpoints" / "last.pt"
    before = stage_ckpt.read_bytes()
    trained, real = [], loop.train

    def counted(cfg, run_dir, *args, **kwargs):
        trained.append(run_dir)
        return real(cfg, run_dir, *args, **kwargs)

    monkeypatch.setattr(loop, "train", counted)
    own = ["scene=triple_arm", "demos.episodes=0", "train.max_frames=64", "train.utd_ratio=0.001"]
    loop.train(_with_stages(*own, stages=[{"scene": "dual_arm", "max_frames": 256}]), run)
    assert trained[0] == run and trained[1] == run / "curriculum" / "0-dual_arm"
    assert stage_ckpt.read_bytes() == before and (run / "done.json").is_file()


def test_a_stage_changes_its_scene_and_the_run_reads_the_world_as_its_own(tmp_path):
    """A stage's overrides set items of its scene's lists (here the bar's amplitude, a tenth of
    the run's): the stage trains on that scene, and the run's networks normalise the bar's
    position and velocity by the run's own ranges and speed bound, not the stage's."""
    run = tmp_path / "run"
    own = ["scene=dual_arm_moving", "demos.episodes=0", "train.max_frames=64", "train.utd_ratio=0.001"]
    smaller = "scene.obstacles.0.motion.amplitude=0.01"
    stage = {"scene": "dual_arm_moving", "max_frames": 256, "overrides": [smaller, "train.utd_ratio=0.25"]}
    cfg = config(*own, "eval.num_queries=10", "eval.every_frames=1000000")
    cfg.curriculum = [stage]
    train(cfg, run)
    stage_dir = run / "curriculum" / "0-dual_arm_moving"
    stage, done = (load_checkpoint(d / "checkpoints" / "last.pt") for d in (stage_dir, run))
    assert stage["config"]["scene"]["obstacles"][0]["motion"]["amplitude"] == 0.01
    assert done["config"]["scene"]["obstacles"][0]["motion"]["amplitude"] == 0.10
    theirs, ours = (s["algorithm"]["loss_module"] for s in (stage, done))
    prefix = "actor_network_params.module.0.module."
    speed, radius = prefix + "velocity_scale", prefix + "layout_radius"
    assert torch.allclose(ours[speed], 10 * theirs[speed])
    assert torch.allclose(ours[radius], 10 * theirs[radius])
    learned = [k for k in ours if k.rsplit(".", 1)[-1] not in SCENE_BUFFERS]
    assert any(k.endswith(".weight") for k in learned)
    assert all(torch.equal(ours[k], theirs[k]) for k in learned)  # the learner itself is the stage's
    assert stage["algorithm"]["num_updates"] > 0 and float(theirs["log_alpha"]) != pytest.approx(
        float(torch.tensor(0.2).log())
    )  # ... and it learned there


@pytest.mark.parametrize(
    ("stages", "overrides", "message"),
    [
        (
            [{"scene": "dual_arm", "max_frames": 64, "epochs": 3}],
            [],
            r"unknown config key curriculum\[0\]\.'epochs",
        ),
        ([{"scene": "quint_arm", "max_frames": 64}], [], r"curriculum\[0\]\.scene: unknown scene 'quint_arm"),
        ([{"scene": "dual_arm"}], [], r"curriculum\[0\] sets none of .*the stage would never stop"),
        (
            [{"scene": "dual_arm", "max_frames": 64, "overrides": ["train.utd_ratio=-1"]}],
            [],
            r"curriculum\[0\]: train\.utd_ratio=-1 is invalid",
        ),
        (
            [{"scene": "dual_arm", "max_wall_time_s": 600}, {"scene": "triple_arm", "max_wall_time_s": 600}],
            ["train.max_wall_time_s=1200"],
            r"stages take max_wall_time_s=1200 s in all, .*train\.max_wall_time_s=1200",
        ),
        (
            [{"scene": "triple_arm", "max_frames": 64}],
            ["network.arch=mlp"],
            r"scenes have \[2, 3\] arms: only network\.arch=arms carries .*network\.arch='mlp'",
        ),
        ("triple_arm", [], r"curriculum='triple_arm' is invalid; expected a list of stages"),
        (
            [{"scene": "triple_arm", "max_frames": 64, "overrides": ["scene.obstacles.7.center=[0, 0, 0]"]}],
            [],
            r"curriculum\[0\]\.overrides: 'scene\.obstacles\.7\.center=\[0, 0, 0\]' sets "
            r"'scene\.obstacles\.7\.center', which the stage's config does not have",
        ),
        (
            [{"scene": "triple_arm", "max_frames": 64, "overrides": ["scene.obstacles.post.size=[1, 1, 1]"]}],
            [],
            r"sets 'scene\.obstacles\.post\.size', which the stage's config does not have",
        ),
    ],
)
def test_a_bad_curriculum_fails_before_anything_is_created(tmp_path, stages, overrides, message):
    run = tmp_path / "run"
    with pytest.raises(ConfigError, match=message):
        train(_with_stages(*overrides, stages=stages), run)
    assert not run.exists()


def test_hex_arm_trains_three_arms_first(tmp_path):
    """The shipped curriculum of hex_arm checks: three arms, then six, within its 60 minutes."""
    from mammrl.training.curriculum import stages

    cfg = config("scene=hex_arm", tiny=False)
    (stage,) = stages(cfg, tmp_path)
    assert stage.config.scene.name == "triple_arm" and stage.config.demos.episodes == 2000
    assert stage.config.train.max_wall_time_s < cfg.train.max_wall_time_s == 3600
    assert cfg.network.arch == "arms" and not tmp_path.joinpath("curriculum").exists()
