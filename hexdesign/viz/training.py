"""Training curves of an evaluation, every seed, halving stages marked: mean reward per step; gates
crossed (solid) and missed (dashed) per episode of exploration; learning rate. A run in the hover trap
shows a reward near 0 with neither crossings nor misses."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

import hexdesign.viz  # noqa: F401
from hexdesign.files import save_figure


def curves_frame(curves: dict) -> pd.DataFrame:
    """One row per (seed, logged epoch)."""
    rows = [{"seed": int(seed), **pt} for seed, pts in curves.items() for pt in pts]
    return pd.DataFrame(rows)


def plot_training_curves(curves: dict, stage_ends: list[int], kept_seed, path: Path, title: str = "") -> Path:
    fig, (ax, ax_gates, ax_lr) = plt.subplots(3, 1, figsize=(8, 8), sharex=True, height_ratios=[3, 2, 1])
    df = curves_frame(curves)
    for i, (seed, run) in enumerate(df.groupby("seed", sort=True) if len(df) else []):
        kept = str(seed) == str(kept_seed)
        color, lw = f"C{i % 10}", 2.2 if kept else 1.0
        ax.plot(run.epoch, run.reward, color=color, lw=lw, label=f"seed {seed}" + (" (kept)" if kept else ""))
        ax_gates.plot(run.epoch, run.crossed, color=color, lw=lw)
        ax_gates.plot(run.epoch, run.missed, color=color, lw=lw, ls="--")
        ax_lr.plot(run.epoch, run.lr, color=color, lw=1.0)
    for e in stage_ends:
        for a in (ax, ax_gates, ax_lr):
            a.axvline(e, color="0.6", ls="--", lw=0.8)
    ax.plot([], [], color="0.6", ls="--", lw=0.8, label="end of a halving stage")
    ax.set(ylabel="mean reward per step")
    fig.suptitle(f"Training curves: {title}" if title else "Training curves")
    ax.legend(fontsize=7, ncol=2)
    ax_gates.set(ylabel="gates per episode\n(crossed —, missed --)")
    ax_lr.set(xlabel="epoch", ylabel="learning rate", yscale="log")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
