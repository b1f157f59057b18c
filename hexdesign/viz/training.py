"""Training curves of an evaluation, every seed, halving stages marked: mean reward per step; gates
crossed (solid) and missed (dashed) per episode of exploration; learning rate. A run in the hover trap
shows a reward near 0 with neither crossings nor misses. With the evaluation's result, its title gives the task
performance the evaluation reports and the gates panel marks the kept policy's measured gates, so the figure alone
tells how the training ended."""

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


def plot_training_curves(curves: dict, stage_ends: list[int], kept_seed, path: Path, title: str = "", result=None) -> Path:
    """result: the evaluation's EvaluationResult (task performance, gates crossed and missed of the kept policy's
    measurement), shown in the title and marked at the last epoch; None draws the curves alone."""
    fig, (ax, ax_gates, ax_lr) = plt.subplots(3, 1, figsize=(8, 8), sharex=True, height_ratios=[3, 2, 1])
    df = curves_frame(curves)
    kept_color = "k"
    for i, (seed, run) in enumerate(df.groupby("seed", sort=True) if len(df) else []):
        kept = str(seed) == str(kept_seed)
        color, lw = f"C{i % 10}", 2.2 if kept else 1.0
        kept_color = color if kept else kept_color
        ax.plot(run.epoch, run.reward, color=color, lw=lw, label=f"seed {seed}" + (" (kept)" if kept else ""))
        ax_gates.plot(run.epoch, run.crossed, color=color, lw=lw)
        ax_gates.plot(run.epoch, run.missed, color=color, lw=lw, ls="--")
        ax_lr.plot(run.epoch, run.lr, color=color, lw=1.0)
    for e in stage_ends:
        for a in (ax, ax_gates, ax_lr):
            a.axvline(e, color="0.6", ls="--", lw=0.8)
    ax.plot([], [], color="0.6", ls="--", lw=0.8, label="end of a halving stage")
    ax.set(ylabel="mean reward per step")
    heading = f"Training curves: {title}" if title else "Training curves"
    if result is not None:
        heading += (f"\nresult: task performance {result.task_performance:.2f} (kept seed {kept_seed}: "
                    f"{result.gates_crossed_mean:.2f} crossed, {result.gates_missed_mean:.2f} missed per test episode)")
        last = stage_ends[-1] if stage_ends else (df.epoch.max() if len(df) else 0)
        ax_gates.plot([last], [result.gates_crossed_mean], ls="", marker="*", ms=12, color=kept_color, mec="k",
                      label="measured, kept policy: crossed")
        ax_gates.plot([last], [result.gates_missed_mean], ls="", marker="X", ms=9, color=kept_color, mec="k",
                      label="measured, kept policy: missed")
        ax_gates.legend(fontsize=7, loc="upper left")
    fig.suptitle(heading)
    ax.legend(fontsize=7, ncol=2)
    ax_gates.set(ylabel="gates per episode\n(crossed —, missed --)")
    ax_lr.set(xlabel="epoch", ylabel="learning rate", yscale="log")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
