"""Best-so-far curve of a study against evaluations, stages shaded, with a reference line (planar)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

import hexdesign.viz  # noqa: F401
from hexdesign.files import save_figure


def plot_best_so_far(history: pd.DataFrame, path: Path, reference: float | None = None, reference_label: str = "planar") -> Path:
    """Against evaluations; beside it, against GPU-epochs (run-epochs trained) when the history has them."""
    epochs = "gpu_epochs" in history and history["run_epochs"].sum() > 0
    if epochs:
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 4.5), gridspec_kw={"width_ratios": [3, 2]})
        ax2.step(history["gpu_epochs"], history["best_so_far"], where="post", lw=2, color="k")
        if reference is not None:
            ax2.axhline(reference, ls="--", color="tab:blue")
        ax2.set(xlabel="GPU-epochs (epochs summed over every run trained)", ylabel="best feasible so far", title="... against training spent")
    else:
        fig, ax = plt.subplots(figsize=(8, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (stage, part) in enumerate(history.groupby("stage", sort=False)):
        ax.axvspan(part["evaluation"].min() - 0.5, part["evaluation"].max() + 0.5, color=colours[i % len(colours)], alpha=0.12, label=stage)
    feasible = history["feasible"].astype(bool) if "feasible" in history else pd.Series(True, index=history.index)
    ax.scatter(history["evaluation"][feasible], history["task_performance"][feasible], s=10, color="0.4", label="evaluation")
    if (~feasible).any():
        ax.scatter(history["evaluation"][~feasible], history["task_performance"][~feasible], s=18, marker="x", color="tab:red",
                   label="cannot hover (scores 0, untrained)")
    if "pruned" in history and history["pruned"].astype(bool).any():
        pruned = history["pruned"].astype(bool)
        ax.scatter(history["evaluation"][pruned], history["task_performance"][pruned], s=14, marker="v", color="tab:orange",
                   label="stopped at a boundary (its value there)")
    ax.step(history["evaluation"], history["best_so_far"], where="post", lw=2, color="k", label="best feasible so far")
    if reference is not None:
        ax.axhline(reference, ls="--", color="tab:blue", label=f"reference {reference_label} ({reference:.1f})")
    ax.set(xlabel="evaluations (in the order they finished)", ylabel="task performance", title="Design study: task performance per evaluation")
    ax.legend(fontsize=8, title="shaded: optimizer stage", title_fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
