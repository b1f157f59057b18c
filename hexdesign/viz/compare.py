"""Comparison figures: bars per design and task, sensitivity curves, and top-view trajectories."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

import hexdesign.viz  # noqa: F401
from hexdesign.files import save_figure


def save(fig, path: Path, tight: bool = True) -> list[Path]:
    """PNG for pages, SVG (vector) for papers."""
    if tight:
        fig.tight_layout()
    paths = [path.with_suffix(".png"), path.with_suffix(".svg")]
    save_figure(fig, paths[0], dpi=110)
    save_figure(fig, paths[1])
    plt.close(fig)
    return paths


def grid(n: int, ncols: int = 3, panel=(4.0, 3.4)):
    """n panels in rows of at most `ncols`: about 12 inches wide, readable at A4 width; unused panels hidden."""
    ncols = max(1, min(ncols, n))
    nrows = max(1, -(-n // ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(panel[0] * ncols, panel[1] * nrows), squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def at_best(means) -> np.ndarray:
    """Which designs have the best mean: those equal to it up to float rounding (means of the same scores summed in
    another order differ in their last bits), so a tie is never decided by the rounding."""
    means = np.asarray(means, float)
    return np.isclose(means, means.max(), rtol=1e-9, atol=1e-9)


def gap_label(gap: float, gap_pct: float, best: bool = False, tied: bool = False) -> str:
    """'best' ('tied best' where several designs share the best mean), '-12%' (of a positive best) or 'best -3.4' (in
    task-performance units, where a percentage is undefined)."""
    if best or gap == 0:
        return "tied best" if tied else "best"
    return f"-{gap_pct:.0f}%" if np.isfinite(gap_pct) else f"best -{gap:.1f}"


def plot_bars(summary: pd.DataFrame, path: Path) -> list[Path]:
    s = summary[summary["field"] == ""]
    panels = list(s.groupby(["variant", "train_task", "eval_task"], sort=False))
    fig, axes = grid(len(panels))
    for ax, ((variant, train, evald), part) in zip(axes, panels):
        x = np.arange(len(part))
        ax.bar(x, part["mean"], yerr=part["std"].fillna(0), capsize=4, color="tab:blue", alpha=0.8)
        gap_pct = part["gap_to_best_pct"] if "gap_to_best_pct" in part else np.full(len(part), np.nan)
        gaps = part["gap_to_best"] if "gap_to_best" in part else part["mean"].max() - part["mean"]
        best = at_best(part["mean"])
        for xi, (m, gap, pct, b) in enumerate(zip(part["mean"], gaps, gap_pct, best)):
            ax.text(xi, m, gap_label(gap, pct, b, best.sum() > 1), ha="center", va="bottom", fontsize=8)
        ax.set_xticks(x, part["design"], rotation=30, ha="right")
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set(title=f"trained {train}, evaluated {evald}" + (f"\n(PPO {variant})" if variant != "default" else ""),
               xlabel="design", ylabel="task performance")
    fig.legend(handles=[Patch(color="tab:blue", alpha=0.8, label="mean over trainings"),
                        Line2D([], [], color="k", marker="_", ms=10, ls="", label="error bar: ± std"),
                        Line2D([], [], ls="", marker="$-x$", color="k",
                               label="text: gap to the best design (-x%: of a positive best; best -x: in task-performance units; "
                                     "tied best: designs sharing the best mean)")],
               loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle("Task performance per design and task (higher is better)")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return save(fig, path, tight=False)


def plot_sensitivity(summary: pd.DataFrame, path: Path) -> list[Path]:
    """One panel per scaled field of each task the sensitivity study ran on, one line per (design, PPO variant):
    variants are never joined into one line, and a line's 0 % point is its unscaled score on that panel's task."""
    s = summary[(summary["train_task"] == summary["eval_task"])]
    panels = list(dict.fromkeys(zip(s.loc[s["field"] != "", "train_task"], s.loc[s["field"] != "", "field"])))
    fig, axes = grid(max(len(panels), 1))
    for ax, (task, fld) in zip(axes, panels):
        for (variant, design), part in s[s["train_task"] == task].groupby(["variant", "design"], sort=False):
            base = part[part["field"] == ""]
            pts = pd.concat([base.assign(field=fld), part[part["field"] == fld]]).sort_values("scale")
            label = design if variant == "default" else f"{design} (PPO {variant})"
            ax.plot(100 * (pts["scale"] - 1), pts["median"], marker="o", ls="-" if variant == "default" else "--", label=label)
        ax.set_title(f"{fld}, scaled up\n(trained and evaluated on {task})", fontsize=9)
        ax.set(xlabel=f"{fld} increase [%]", ylabel="median task performance")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Sensitivity to harder tasks: one task parameter scaled up at a time")
    fig.tight_layout()
    return save(fig, path, tight=False)


def plot_trajectories(trajectories: dict, gate_size: float, path: Path) -> list[Path]:
    fig, ax = plt.subplots(figsize=(9, 4))
    for i, (name, tr) in enumerate(trajectories.items()):
        p = tr["pos"]
        ax.plot(p[:, 0], p[:, 1], lw=1.5, label=name)
        if i == 0:
            for g in np.unique(np.round(tr["gates"], 6), axis=0):
                ax.plot([g[0], g[0]], [g[1] - gate_size / 2, g[1] + gate_size / 2], color="0.3", lw=3)
    ax.plot([], [], color="0.3", lw=3, label="gate (of the first design's episode)")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="One episode per design of its kept policy, top view", aspect="equal")
    ax.legend(fontsize=8)
    return save(fig, path)
