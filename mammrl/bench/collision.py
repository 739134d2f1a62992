"""Collision-checking speed: the torch checker against the MuJoCo reference, same run.

The last line compares the two at the largest batch with the target for a 2-core CPU: the
torch checker at batch 65,536 at least 5x the MuJoCo reference's configurations per second.
"""

from __future__ import annotations

import argparse

import torch

from mammrl.bench.common import median_time, print_table
from mammrl.scene import load_scene
from mammrl.scene.reference import MujocoChecker

TARGET_RATIO = 5.0


def run(
    scene_name: str = "dual_arm",
    device: str = "cpu",
    batches=(1, 1024, 65536),
    repeats: int = 7,
    segments: int = 1024,
    max_step: float = 0.05,
    seed: int = 0,
) -> dict[str, float]:
    """Print the table; return the headline figures (configurations per second)."""
    dev = torch.device(device)
    scene = load_scene(scene_name, device=dev)
    ref = MujocoChecker(scene.spec)
    g = torch.Generator(device=dev).manual_seed(seed)
    q = scene.sample_uniform(max(batches), g)
    q_cpu = q.cpu().double().numpy()

    rows, figures = [], {}
    for batch in batches:
        t_torch = median_time(lambda b=batch: scene.in_collision(q[:b]), repeats, dev)
        t_ref = median_time(lambda b=batch: ref.in_collision(q_cpu[:b]), repeats, torch.device("cpu"))
        torch_rate, ref_rate = batch / t_torch, batch / t_ref
        figures[f"torch@{batch}"], figures[f"mujoco@{batch}"] = torch_rate, ref_rate
        rows.append(
            [f"torch ({dev.type})", f"{batch:,}", f"{torch_rate:,.0f}", f"{torch_rate / ref_rate:.2f}"]
        )
        rows.append(["mujoco reference", f"{batch:,}", f"{ref_rate:,.0f}", "1.00"])

    q0, q1 = scene.sample_uniform(segments, g), scene.sample_uniform(segments, g)
    points = int((torch.ceil(torch.linalg.vector_norm(q1 - q0, dim=-1) / max_step).clamp(min=1) + 1).sum())
    t_seg = median_time(lambda: scene.segment_valid(q0, q1, max_step), repeats, dev)
    figures["segments/s"] = segments / t_seg
    rows.append(
        [
            f"segment_valid, torch (max_step {max_step})",
            f"{segments:,} segments ({points:,} configurations)",
            f"{points / t_seg:,.0f} ({segments / t_seg:,.0f} segments/s)",
            f"{points / t_seg / figures[f'mujoco@{max(batches)}']:.2f}",
        ]
    )
    print_table(
        f"collision checking on {scene_name}: configurations per second (median of {repeats})",
        dev,
        ["checker", "batch", "configurations/s", "x MuJoCo (same batch)"],
        rows,
    )
    big = max(batches)
    ratio = figures[f"torch@{big}"] / figures[f"mujoco@{big}"]
    figures["ratio"] = ratio
    verdict = "meets" if ratio >= TARGET_RATIO else "MISSES"
    print(f"torch / MuJoCo at batch {big:,}: {ratio:.2f}x ({verdict} the target of {TARGET_RATIO:.0f}x)")
    return figures


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mammrl.bench collision", description=__doc__)
    p.add_argument("--scene", default="dual_arm")
    p.add_argument("--device", default="cpu")
    p.add_argument("--batches", default="1,1024,65536", help="comma-separated batch sizes")
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--segments", type=int, default=1024)
    p.add_argument("--max-step", type=float, default=0.05)
    a = p.parse_args(argv)
    run(a.scene, a.device, tuple(int(b) for b in a.batches.split(",")), a.repeats, a.segments, a.max_step)
