"""PRM speed: roadmap build time and per-query time.

The roadmap is built fresh (no cache), then queried one query at a time and batched. The
last line compares build and single-query times with the targets for the paper's 35,000
samples on a 2-core CPU: build under 60 s, a query under 50 ms.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from mammrl.bench.common import print_table
from mammrl.envs import EnvConfig
from mammrl.planners import make_prm
from mammrl.problem import make_query_set
from mammrl.scene import load_scene

BUILD_TARGET_S, QUERY_TARGET_S = 60.0, 0.050


def run(
    scene_name: str = "dual_arm", n_samples: int = 35_000, k: int = 10, queries: int = 100
) -> dict[str, float]:
    scene = load_scene(scene_name)
    prm = make_prm(scene, {"n_samples": n_samples, "k": k}, cache_dir=None)
    t0 = time.perf_counter()
    rm = prm.roadmap
    build = time.perf_counter() - t0
    qs = make_query_set(scene, queries, seed=0, min_distance=EnvConfig.from_file().goal_tolerance)
    singles = [prm.plan(qs.start[i : i + 1], qs.goal[i : i + 1]) for i in range(queries)]
    single = statistics.median(r.time_s for r in singles)
    batch = prm.plan(qs.start, qs.goal)
    success = sum(bool(r.success[0]) for r in singles) / queries
    rows = [
        ["roadmap build", f"{n_samples:,} samples, k={k}", f"{build:.1f} s", f"{rm.num_edges:,} valid edges"],
        [
            "query, one at a time (median)",
            f"{queries} queries",
            f"{single * 1e3:.1f} ms",
            f"success {success:.2f}",
        ],
        [
            "query, batched",
            f"{queries} queries",
            f"{batch.time_s / queries * 1e3:.1f} ms per query",
            f"success {batch.success_rate:.2f}",
        ],
    ]
    print_table(f"PRM on {scene_name}", torch.device("cpu"), ["what", "size", "time", "notes"], rows)
    ok = build < BUILD_TARGET_S and single < QUERY_TARGET_S
    print(
        f"build {build:.1f} s (target < {BUILD_TARGET_S:.0f} s), query {single * 1e3:.1f} ms "
        f"(target < {QUERY_TARGET_S * 1e3:.0f} ms): {'meets' if ok else 'MISSES'} the targets"
    )
    return {
        "build_s": build,
        "query_s": single,
        "batched_query_s": batch.time_s / queries,
        "success": success,
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench prm", description=__doc__)
    p.add_argument("--scene", default="dual_arm")
    p.add_argument("--samples", type=int, default=35_000)
    p.add_argument("--k", type=int, default=10)
    p.add_argument("--queries", type=int, default=100)
    a = p.parse_args(argv)
    run(a.scene, a.samples, a.k, a.queries)
