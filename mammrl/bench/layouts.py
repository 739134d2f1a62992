"""The layout distribution of a scene with randomised obstacles, and the checker on it.

Two tables. The distribution: over many layouts drawn from the scene, the fraction of
uniformly random configurations in collision and of straight-line queries (valid start and
goal, as the MDP draws them) whose segment is blocked, per layout (median and the 10-90%
range), beside the fixed scene ``--fixed`` (the paper's ``dual_arm``). The checker: one
layout per row in one batched call, against the same batch in the nominal layout (the price
of per-row layouts) and against a Python loop that builds each layout's fixed scene.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from mammrl.bench.common import check_counts, median_time, print_table
from mammrl.envs import EnvConfig
from mammrl.problem.sampling import sample_queries
from mammrl.scene import load_scene

__all__ = ["run"]


def _fractions(scene, layouts, configs: int, queries: int, step: float, gen) -> tuple[np.ndarray, np.ndarray]:
    """Per layout (L, K, 9; None: the scene's own obstacles, one "layout"): the fraction of
    random configurations in collision and of straight lines blocked."""
    tol = EnvConfig.from_file().goal_tolerance
    n = 1 if layouts is None else len(layouts)
    lay_c = None if layouts is None else torch.from_numpy(np.repeat(layouts, configs, axis=0))
    q = scene.sample_uniform(n * configs, gen)
    hit = scene.in_collision(q, lay_c).reshape(n, configs).float().mean(-1).numpy()
    lay_q = None if layouts is None else torch.from_numpy(np.repeat(layouts, queries, axis=0)).to(scene.dtype)
    start, goal = sample_queries(scene, n * queries, gen, tol, obstacles=lay_q)
    free = scene.segment_valid(start, goal, step, obstacles=lay_q)
    blocked = (~free).reshape(n, queries).float().mean(-1).numpy()
    return hit, blocked


def _cells(x: np.ndarray) -> list[str]:
    return [
        f"{np.median(x):.3f}",
        f"[{np.quantile(x, 0.1):.3f}, {np.quantile(x, 0.9):.3f}]",
        f"{x.mean():.3f}",
    ]


def run(
    scene_name: str = "dual_arm_layouts",
    fixed_name: str = "dual_arm",
    layouts: int = 200,
    configs: int = 2000,
    queries: int = 200,
    step: float = 0.01,
    batch: int = 8192,
    repeats: int = 5,
    seed: int = 0,
) -> dict[str, float]:
    """Print both tables; return the headline figures. Every count must be an integer >= 1
    (``ValueError`` naming it), checked before anything is loaded."""
    check_counts(
        options=False, layouts=layouts, configs=configs, queries=queries, batch=batch, repeats=repeats
    )
    scene, fixed = load_scene(scene_name), load_scene(fixed_name)
    cpu = torch.device("cpu")
    gen = torch.Generator().manual_seed(seed)
    lay = scene.sample_layouts(layouts, seed=seed)
    hit, blocked = _fractions(scene, lay, configs, queries, step, gen)
    hit_f, blocked_f = _fractions(fixed, None, configs * 50, queries * 50, step, gen)
    rows = [
        [f"{scene_name} ({layouts} layouts)", "configurations in collision", *_cells(hit)],
        ["", "straight-line queries blocked", *_cells(blocked)],
        [f"{fixed_name} (fixed)", "configurations in collision", f"{hit_f[0]:.3f}", "-", f"{hit_f[0]:.3f}"],
        ["", "straight-line queries blocked", f"{blocked_f[0]:.3f}", "-", f"{blocked_f[0]:.3f}"],
    ]
    print_table(
        f"the layout distribution of {scene_name}: per layout, {configs:,} uniform configurations "
        f"and {queries} straight-line queries (certified at {step} rad)",
        cpu,
        ["scene", "fraction", "median over layouts", "10-90% of layouts", "mean"],
        rows,
    )

    q = scene.sample_uniform(batch, gen)
    per_row = torch.from_numpy(scene.sample_layouts(batch, seed=seed + 1))
    t_rows = median_time(lambda: scene.in_collision(q, per_row), repeats, cpu)
    t_nominal = median_time(lambda: scene.in_collision(q), repeats, cpu)
    loop_n = min(32, batch)  # the loop's rate from a few layouts: it grows linearly
    t0 = time.perf_counter()
    for i in range(loop_n):
        scene.with_obstacles(per_row[i]).in_collision(q[i : i + 1])
    t_loop = (time.perf_counter() - t0) / loop_n
    rate_rows, rate_nominal, rate_loop = batch / t_rows, batch / t_nominal, 1 / t_loop
    print_table(
        f"collision checks with one layout per row on {scene_name} (batch {batch:,}, median of {repeats})",
        cpu,
        ["checker", "configurations/s", "x one layout per row"],
        [
            ["one layout per row, one batched call", f"{rate_rows:,.0f}", "1.00"],
            ["the nominal layout for every row", f"{rate_nominal:,.0f}", f"{rate_nominal / rate_rows:.2f}"],
            [
                "a Python loop: each row's fixed scene (with_obstacles)",
                f"{rate_loop:,.1f}",
                f"{rate_loop / rate_rows:.5f}",
            ],
        ],
    )
    return {
        "collision_median": float(np.median(hit)),
        "blocked_median": float(np.median(blocked)),
        "fixed_collision": float(hit_f[0]),
        "fixed_blocked": float(blocked_f[0]),
        "per_row_rate": rate_rows,
        "nominal_rate": rate_nominal,
        "loop_rate": rate_loop,
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench layouts", description=__doc__)
    p.add_argument("--scene", default="dual_arm_layouts")
    p.add_argument("--fixed", default="dual_arm", help="a fixed scene to compare with")
    p.add_argument("--layouts", type=int, default=200)
    p.add_argument("--configs", type=int, default=2000, help="uniform configurations per layout")
    p.add_argument("--queries", type=int, default=200, help="straight-line queries per layout")
    p.add_argument("--batch", type=int, default=8192)
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args(argv)
    check_counts(layouts=a.layouts, configs=a.configs, queries=a.queries, batch=a.batch, repeats=a.repeats)
    run(a.scene, a.fixed, a.layouts, a.configs, a.queries, batch=a.batch, repeats=a.repeats)
