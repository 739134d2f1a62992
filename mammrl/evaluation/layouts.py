"""The layout sweep's table and figure: planners over queries that each carry a layout.

``layouts.md`` / ``layouts.csv``: per planner its success, its mean cost over the reference's
on the queries both solved, and its planning time per query (for a per-layout planner, its
layout's build shared by that layout's queries); ``fig_layouts.png``: per layout, each
planner's success and cost ratio against the post's (the first randomised obstacle's)
position.
"""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mammrl.evaluation.core import Evaluation  # noqa: E402
from mammrl.planners.layouts import layout_groups  # noqa: E402

__all__ = ["layout_figure", "layout_table"]

_COLUMNS = (
    "planner",
    "success",
    "cost_over_reference",
    "both_with_reference",
    "time_ms_mean",
    "time_ms_median",
)


def _fmt(x, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and np.isnan(x)) else format(x, spec)


def layout_table(
    ev: Evaluation, out_dir: Path, extra: dict[str, dict] | None = None, notes: list[str] = ()
) -> dict[str, Path]:
    """``layouts.md`` and ``layouts.csv`` of a layout sweep; ``extra``: more rows (a
    fixed-layout policy on its own scene, for the time comparison), planner -> summary row."""
    groups = layout_groups(ev.queries.obstacles)
    rows = {**ev.summary, **(extra or {})}
    title = (
        f"Layout sweep: {len(ev.queries)} queries over {len(groups)} layouts "
        f"({len(ev.queries) // max(len(groups), 1)} each), every path validated in its own layout"
    )
    lines = [
        title,
        "",
        "| planner | success | cost / reference (both solved) | queries both solved | "
        "time per query (ms, mean) | (median) |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        lines.append(
            f"| {name} | {_fmt(r.get('success'), '.3f')} | {_fmt(r.get('cost_over_reference'), '.4f')} | "
            f"{r.get('both_with_reference', '-')} | {_fmt(r.get('time_ms_mean'), '.2f')} | "
            f"{_fmt(r.get('time_ms_median'), '.2f')} |"
        )
    if notes:
        lines += ["", *notes]
    out_dir = Path(out_dir)
    files = {"layouts_md": out_dir / "layouts.md", "layouts_csv": out_dir / "layouts.csv"}
    files["layouts_md"].write_text("\n".join(lines) + "\n")
    with open(files["layouts_csv"], "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(_COLUMNS)
        for name, r in rows.items():
            writer.writerow([name, *("" if r.get(c) is None else r.get(c) for c in _COLUMNS[1:])])
    return files


def per_layout(ev: Evaluation, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per layout of the sweep: the first randomised obstacle's (x, y) (L, 2), the planner's
    success rate (L,) and its mean cost over the reference's on the queries both solved (L,)."""
    rec, ref = ev.records[name], ev.records.get(ev.reference) if ev.reference else None
    xy, success, ratio = [], [], []
    for layout, rows in layout_groups(ev.queries.obstacles):
        xy.append(layout[0, :2])
        success.append(rec.success[rows].mean())
        both = rows[rec.success[rows] & ref.success[rows]] if ref is not None else rows[:0]
        ratio.append(rec.cost[both].mean() / ref.cost[both].mean() if len(both) else np.nan)
    return np.array(xy), np.array(success), np.array(ratio)


def layout_figure(ev: Evaluation, out: Path, planners: list[str]) -> Path:
    """Success and cost / reference per layout against the post's position, one row of two
    panels per planner."""
    fig, axes = plt.subplots(len(planners), 2, figsize=(10, 3.6 * len(planners)), squeeze=False)
    for row, name in zip(axes, planners, strict=True):
        xy, success, ratio = per_layout(ev, name)
        a = row[0].scatter(xy[:, 0], xy[:, 1], c=success, cmap="viridis", vmin=0, vmax=1, s=40)
        fig.colorbar(a, ax=row[0], label="success")
        row[0].set_title(f"{name}: success per layout (mean {success.mean():.3f})")
        finite = np.isfinite(ratio)
        b = row[1].scatter(xy[finite, 0], xy[finite, 1], c=ratio[finite], cmap="magma_r", s=40)
        fig.colorbar(b, ax=row[1], label="cost / reference")
        row[1].set_title(f"{name}: cost / reference per layout")
        for ax in row:
            ax.set_xlabel("post x (m)")
            ax.set_ylabel("post y (m)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return Path(out)
