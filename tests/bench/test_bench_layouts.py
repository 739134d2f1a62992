"""``python -m mammrl.bench layouts`` with tiny sizes: both tables, their figures recomputed
here layout by layout in each layout's own fixed scene, the rates from scripted timings."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from mammrl.bench import layouts
from mammrl.bench import main as bench_main
from mammrl.envs import EnvConfig
from mammrl.problem.sampling import sample_queries
from mammrl.scene import load_scene

LAYOUTS, CONFIGS, QUERIES, BATCH, SEED = 4, 20, 4, 32, 0


def _cells(x: np.ndarray) -> str:
    """A fraction's cells as the table prints them: median, 10-90% range, mean."""
    return f"{np.median(x):.3f} | [{np.quantile(x, 0.1):.3f}, {np.quantile(x, 0.9):.3f}] | {x.mean():.3f}"


def expected_fractions(scene, fixed):
    """The benchmark's draws (its seed's generator, in its order), each checked here in its
    layout's own fixed scene (``with_obstacles``) rather than with one layout per row."""
    tol = EnvConfig.from_file().goal_tolerance
    gen = torch.Generator().manual_seed(SEED)
    lay = scene.sample_layouts(LAYOUTS, seed=SEED)
    own = [scene.with_obstacles(layout) for layout in lay]
    q = scene.sample_uniform(LAYOUTS * CONFIGS, gen).reshape(LAYOUTS, CONFIGS, -1)
    hit = np.array([own[i].in_collision(q[i]).float().mean().item() for i in range(LAYOUTS)])
    per_query = torch.from_numpy(np.repeat(lay, QUERIES, axis=0)).to(scene.dtype)
    start, goal = sample_queries(scene, LAYOUTS * QUERIES, gen, tol, obstacles=per_query)
    start, goal = start.reshape(LAYOUTS, QUERIES, -1), goal.reshape(LAYOUTS, QUERIES, -1)
    assert all(own[i].is_valid(start[i]).all() and own[i].is_valid(goal[i]).all() for i in range(LAYOUTS))
    blocked = np.array(
        [(~own[i].segment_valid(start[i], goal[i], 0.01)).float().mean().item() for i in range(LAYOUTS)]
    )
    qf = fixed.sample_uniform(CONFIGS * 50, gen)
    hit_fixed = fixed.in_collision(qf).float().mean().item()
    sf, gf = sample_queries(fixed, QUERIES * 50, gen, tol)
    blocked_fixed = (~fixed.segment_valid(sf, gf, 0.01)).float().mean().item()
    return hit, blocked, hit_fixed, blocked_fixed


def test_layouts_benchmark_prints_both_tables(capsys, monkeypatch):
    """The command line with tiny sizes: the distribution's table equals the fractions
    computed here, and the checker's rates follow from scripted timings (the per-row batch
    1 ms, the nominal batch 0.5 ms, the Python loop 10 ms a layout). The loop's fixed
    scenes are recorded rather than built (32 scene builds would take most of the time)."""
    timed, loop, loaded = [], [], {}

    def fake_median(fn, repeats, device, min_time=0.05):
        fn()  # each timed call still runs once
        timed.append(repeats)
        return [1e-3, 5e-4][len(timed) - 1]

    clock = iter([100.0, 100.0 + 32 * 0.01])  # around the loop over 32 layouts' fixed scenes
    monkeypatch.setattr(layouts, "median_time", fake_median)
    monkeypatch.setattr(layouts, "time", SimpleNamespace(perf_counter=lambda: next(clock)))

    def load(name):
        scene = loaded[name] = load_scene(name)
        if scene.layouts is not None:  # the loop's scenes: which layout, which configuration

            def with_obstacles(layout):
                return SimpleNamespace(in_collision=lambda q: loop.append((np.asarray(layout), q)))

            scene.with_obstacles = with_obstacles  # this instance's; removed after the run
        return scene

    monkeypatch.setattr(layouts, "load_scene", load)
    figures = {}
    real_run = layouts.run
    monkeypatch.setattr(layouts, "run", lambda *a, **k: figures.update(real_run(*a, **k)))
    status = bench_main(
        ["layouts", "--layouts", str(LAYOUTS), "--configs", str(CONFIGS), "--queries", str(QUERIES)]
        + ["--batch", str(BATCH), "--repeats", "2"]
    )
    out = capsys.readouterr().out
    assert status == 0 and timed == [2, 2]
    scene, fixed = loaded["dual_arm_layouts"], loaded["dual_arm"]
    del scene.with_obstacles

    # the loop visits 32 rows, each in its own layout (the per-row batch's, drawn with seed 1)
    per_row = scene.sample_layouts(BATCH, seed=SEED + 1)
    assert len(loop) == 32
    for i, (layout, q) in enumerate(loop):
        np.testing.assert_array_equal(layout, per_row[i])
        assert q.shape == (1, scene.dof)

    hit, blocked, hit_fixed, blocked_fixed = expected_fractions(scene, fixed)
    assert 0 < hit.mean() < 1 and hit_fixed > 0  # a layout matters: the figures are not all 0 or 1
    assert figures["collision_median"] == pytest.approx(np.median(hit))
    assert figures["blocked_median"] == pytest.approx(np.median(blocked))
    assert figures["fixed_collision"] == pytest.approx(hit_fixed)
    assert figures["fixed_blocked"] == pytest.approx(blocked_fixed)
    name = f"dual_arm_layouts ({LAYOUTS} layouts)"
    assert f"| {name} | configurations in collision | {_cells(hit)} |" in out
    assert f"|  | straight-line queries blocked | {_cells(blocked)} |" in out
    assert (
        f"| dual_arm (fixed) | configurations in collision | {hit_fixed:.3f} | - | {hit_fixed:.3f} |" in out
    )
    assert f"|  | straight-line queries blocked | {blocked_fixed:.3f} | - | {blocked_fixed:.3f} |" in out
    assert f"{CONFIGS:,} uniform configurations and {QUERIES} straight-line queries" in out

    assert figures["per_row_rate"] == pytest.approx(BATCH / 1e-3)
    assert figures["nominal_rate"] == pytest.approx(BATCH / 5e-4)
    assert figures["loop_rate"] == pytest.approx(100.0)
    assert f"(batch {BATCH:,}, median of 2)" in out
    assert "| one layout per row, one batched call | 32,000 | 1.00 |" in out
    assert "| the nominal layout for every row | 64,000 | 2.00 |" in out
    assert f"| a Python loop: each row's fixed scene (with_obstacles) | 100.0 | {100 / 32_000:.5f} |" in out
