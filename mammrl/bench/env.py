"""Environment speed: steps per second of the batched torch env against the dm_control
backend, same run, through ``step_and_maybe_reset`` (what a collector calls).

The last line compares the batched env at the largest N with the targets for a 2-core CPU:
at N = 4,096 at least 100x the dm_control backend's steps per second, and at least 10^5
steps per second.
"""

from __future__ import annotations

import argparse

import torch

from mammrl.bench.common import check_counts, int_list, median_time, print_table
from mammrl.envs import make_env

TARGET_RATIO, TARGET_RATE = 100.0, 1e5


def _stepper(env, seed: int):
    g = torch.Generator().manual_seed(seed)
    shape = env.action_spec.shape
    actions = [
        (torch.rand(shape, generator=g, dtype=torch.float64) * 2 - 1).to(env.action_spec.dtype)
        for _ in range(16)
    ]
    state = {"td": env.reset(), "i": 0}

    def step():
        td = state["td"].set("action", actions[state["i"] % 16].to(env.device))
        _, state["td"] = env.step_and_maybe_reset(td)
        state["i"] += 1

    return step


def run(
    scene: str = "dual_arm", device: str = "cpu", sizes=(1, 256, 4096), repeats: int = 7
) -> dict[str, float]:
    dev = torch.device(device)
    figures, rows = {}, []
    dm = make_env(scene, backend="dm_control", seed=0)
    t_dm = median_time(_stepper(dm, 0), repeats, torch.device("cpu"), min_time=0.2)
    figures["dm_control@1"] = 1 / t_dm
    for n in sizes:
        env = make_env(scene, num_envs=n, device=dev, seed=0)
        t = median_time(_stepper(env, 0), repeats, dev, min_time=0.2)
        figures[f"torch@{n}"] = n / t
        rows.append([f"torch ({dev.type})", f"{n:,}", f"{n / t:,.0f}", f"{n / t * t_dm:.1f}"])
    rows.append(["dm_control (MuJoCo checks)", "1", f"{1 / t_dm:,.0f}", "1.0"])
    print_table(
        f"environment steps per second on {scene} (median of {repeats})",
        dev,
        ["backend", "num_envs", "env steps/s", "x dm_control"],
        rows,
    )
    big = max(sizes)
    ratio = figures[f"torch@{big}"] / figures["dm_control@1"]
    figures["ratio"] = ratio
    rate = figures[f"torch@{big}"]
    print(
        f"torch at N={big:,}: {rate:,.0f} steps/s ({'meets' if rate >= TARGET_RATE else 'MISSES'} "
        f"the target of {TARGET_RATE:,.0f}), {ratio:.0f}x dm_control "
        f"({'meets' if ratio >= TARGET_RATIO else 'MISSES'} the target of {TARGET_RATIO:.0f}x)"
    )
    return figures


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench env", description=__doc__)
    p.add_argument("--scene", default="dual_arm")
    p.add_argument("--device", default="cpu")
    p.add_argument("--sizes", default="1,256,4096", help="comma-separated num_envs")
    p.add_argument("--repeats", type=int, default=7)
    a = p.parse_args(argv)
    sizes = int_list("--sizes", a.sizes)
    check_counts(repeats=a.repeats)
    run(a.scene, a.device, sizes, a.repeats)
