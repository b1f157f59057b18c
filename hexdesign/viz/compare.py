"""Comparison figures: bars per design and task, sensitivity curves, and top-view trajectories."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import hexdesign.viz  # noqa: F401


def save(fig, path: Path) -> list[Path]:
    """PNG for pages, SVG (vector) for papers."""
    fig.tight_layout()
    paths = [path.with_suffix(".png"), path.with_suffix(".svg")]
    fig.savefig(paths[0], dpi=110)
    fig.savefig(paths[1])
    plt.close(fig)
    return paths


def plot_bars(summary: pd.DataFrame, path: Path) -> list[Path]:
    s = summary[summary["field"] == ""]
    panels = list(s.groupby(["variant", "train_task", "eval_task"], sort=False))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.8), squeeze=False)
    for ax, ((variant, train, evald), part) in zip(axes[0], panels):
        x = np.arange(len(part))
        ax.bar(x, part["mean"], yerr=part["std"].fillna(0), capsize=4, color="tab:blue", alpha=0.8)
        for xi, (m, gap) in enumerate(zip(part["mean"], part["gap_to_best_pct"])):
            ax.text(xi, m, f"{-gap:.0f}%" if gap else "best", ha="center", va="bottom", fontsize=8)
        ax.set_xticks(x, part["design"], rotation=30)
        ax.set(title=f"trained {train}, evaluated {evald}" + (f" ({variant})" if variant != "default" else ""), ylabel="task performance")
    return save(fig, path)


def plot_sensitivity(summary: pd.DataFrame, path: Path) -> list[Path]:
    s = summary[(summary["train_task"] == summary["eval_task"])]
    fields = [f for f in s["field"].unique() if f]
    fig, axes = plt.subplots(1, max(len(fields), 1), figsize=(4.2 * max(len(fields), 1), 3.6), squeeze=False)
    for ax, fld in zip(axes[0], fields):
        for design, part in s.groupby("design", sort=False):
            base = part[part["field"] == ""]
            pts = pd.concat([base.assign(field=fld), part[part["field"] == fld]]).sort_values("scale")
            ax.plot(100 * (pts["scale"] - 1), pts["median"], marker="o", label=design)
        ax.set(xlabel=f"{fld} increase [%]", ylabel="median task performance", title=fld)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    return save(fig, path)


def plot_trajectories(trajectories: dict, gate_size: float, path: Path) -> list[Path]:
    fig, ax = plt.subplots(figsize=(9, 4))
    for i, (name, tr) in enumerate(trajectories.items()):
        p = tr["pos"]
        ax.plot(p[:, 0], p[:, 1], lw=1.5, label=name)
        if i == 0:
            for g in np.unique(np.round(tr["gates"], 6), axis=0):
                ax.plot([g[0], g[0]], [g[1] - gate_size / 2, g[1] + gate_size / 2], color="0.3", lw=3)
    ax.set(xlabel="x [m]", ylabel="y [m]", title="one episode per design (top view; gates of the first design in grey)", aspect="equal")
    ax.legend(fontsize=8)
    return save(fig, path)
