"""Pictures and tables of workcells: cells drawn from a family, seen from above, and an
evaluation's figures per arm count over held-out cells (:func:`cell_table`).

``python -m mammrl.evaluation.workcells --cells 12 --seed 0 --figure docs/img/workcells.png``
draws cells of ``conf/scene/workcells.yaml`` (:func:`mammrl.scene.workcells.sample_workcells`):
each arm's boxes at the middle of its joint ranges, posts and beams shaded by height, the
fitted arrangement in the title.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

from mammrl.scene import load_scene, parse_scene_spec  # noqa: E402
from mammrl.scene.workcells import WorkcellFamily, is_floor, load_family, sample_workcells  # noqa: E402

__all__ = ["cell_figure", "cell_table"]


def cell_table(ev, scene, out_dir: Path) -> dict[str, Path]:
    """``cells.md`` and ``cells.csv`` of an evaluation over a family's held-out cells: per
    planner and arm count, the queries, the success, the mean cost over the queries every
    planner solved, and the median planning time per query."""
    import csv

    from mammrl.planners.layouts import layout_groups

    counts = scene.cells.arms_present(torch.as_tensor(ev.queries.obstacles)).sum(-1).cpu().numpy()
    common = ev.common
    rows = []
    for name, rec in ev.records.items():
        for m in [*sorted(set(counts.tolist())), None]:
            mine = np.ones(len(counts), dtype=bool) if m is None else counts == m
            both = mine & common
            rows.append(
                {
                    "planner": name,
                    "arms": "all" if m is None else int(m),
                    "queries": int(mine.sum()),
                    "success": float(rec.success[mine].mean()),
                    "cost_common": float(rec.cost[both].mean()) if both.any() else float("nan"),
                    "common": int(both.sum()),
                    "time_ms_median": float(np.median(rec.time_s[mine]) * 1e3),
                }
            )
    out_dir = Path(out_dir)
    with open(out_dir / "cells.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        f"Held-out cells: {len(counts)} queries over {len(layout_groups(ev.queries.obstacles))} cells, "
        "every path validated in its own cell",
        "",
        "| planner | arms | queries | success | mean cost (common) | common | time per query (ms, median) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cost = "-" if math.isnan(r["cost_common"]) else f"{r['cost_common']:.4f}"
        lines.append(
            f"| {r['planner']} | {r['arms']} | {r['queries']} | {r['success']:.3f} | {cost} | "
            f"{r['common']} | {r['time_ms_median']:.2f} |"
        )
    (out_dir / "cells.md").write_text("\n".join(lines) + "\n")
    return {"cells_md": out_dir / "cells.md", "cells_csv": out_dir / "cells.csv"}


def _footprint(centre: np.ndarray, rot: np.ndarray, half: np.ndarray) -> np.ndarray:
    """The outline, seen from above, of a box's shadow: the hull of its 8 corners in x, y."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    pts = (centre + (signs * half) @ rot.T)[:, :2]
    return pts[ConvexHull(pts).vertices]


def cell_figure(cells: list[dict], out: Path, family: WorkcellFamily | None = None, cols: int = 4) -> Path:
    """A grid of the ``cells`` (scene-file mappings) seen from above, saved to ``out``."""
    family = family or load_family()
    rows = math.ceil(len(cells) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.2 * rows), squeeze=False)
    cmap = plt.get_cmap("viridis")
    for ax, cell in zip(axes.flat, cells, strict=False):
        spec = parse_scene_spec(cell, cell["name"])
        scene = load_scene(spec, dtype=torch.float64, compiled=False)
        q = ((scene.joint_low + scene.joint_high) / 2)[None]
        centres, rots, half = (t.numpy() for t in scene.boxes(q))
        n_arm_boxes = spec.box_offsets()[-1]
        for k in range(n_arm_boxes):
            ax.add_patch(
                Polygon(_footprint(centres[0, k], rots[0, k], half[k]), fc="#c8c8c8", ec="#555", lw=0.5)
            )
        for arm in spec.arms:
            yaw = math.atan2(arm.rot[1][0], arm.rot[0][0])
            ax.annotate(
                "",
                xy=(arm.pos[0] + 0.08 * math.cos(yaw), arm.pos[1] + 0.08 * math.sin(yaw)),
                xytext=arm.pos[:2],
                arrowprops={"arrowstyle": "->", "color": "#b22", "lw": 1},
            )
        for o in spec.obstacles:
            if is_floor(o):
                continue
            top = o.center[2] + o.size[2] / 2
            colour = cmap(min(top / 1.0, 1.0))
            outline = _footprint(np.asarray(o.center), np.asarray(o.rot), np.asarray(o.size) / 2)
            ax.add_patch(Polygon(outline, fc=colour, ec="k", lw=0.6, alpha=0.85))
        fit = family.best_fit(spec)[0]
        what = "r" if fit.arrangement == "ring" else "s"
        ax.set_title(
            f"{len(spec.arms)} arms, {fit.arrangement} ({what} = {fit.size:.2f} m), "
            f"{len(spec.obstacles) - 1} boxes",
            fontsize=8,
        )
        xy = np.array([a.pos[:2] for a in spec.arms])
        mid = (xy.min(0) + xy.max(0)) / 2
        span = max(float(np.ptp(xy, 0).max()) / 2 + 0.45, 0.6)
        ax.set_xlim(mid[0] - span, mid[0] + span)
        ax.set_ylim(mid[1] - span, mid[1] + span)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
    for ax in list(axes.flat)[len(cells) :]:
        ax.axis("off")
    fig.suptitle(
        "Cells of the workcells family, from above (grey: arms at mid-range, red: facing; "
        "boxes coloured by the height of their top, 0 to 1 m)",
        fontsize=9,
    )
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--family", default="workcells", help="a scene with a 'cell:' section (name or path)")
    p.add_argument("--cells", type=int, default=12)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--figure", type=Path, required=True)
    args = p.parse_args(argv)
    family = load_family(args.family)
    print(cell_figure(sample_workcells(args.cells, args.seed, family), args.figure, family))


if __name__ == "__main__":
    main()
