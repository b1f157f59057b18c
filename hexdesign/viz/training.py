"""Training curves of an evaluation: mean reward per epoch for every seed, halving stages marked."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt

import hexdesign.viz  # noqa: F401


def plot_training_curves(curves: dict, stage_ends: list[int], kept_seed, path: Path, title: str = "") -> Path:
    fig, (ax, ax_lr) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, height_ratios=[3, 1])
    for seed, pts in curves.items():
        if not pts:
            continue
        ep, rew, lr = zip(*pts)
        kept = str(seed) == str(kept_seed)
        ax.plot(ep, rew, lw=2.2 if kept else 1.0, label=f"seed {seed}" + (" (kept)" if kept else ""))
        ax_lr.plot(ep, lr, lw=1.0)
    for e in stage_ends:
        for a in (ax, ax_lr):
            a.axvline(e, color="0.6", ls="--", lw=0.8)
    ax.set(ylabel="mean reward per step", title=title)
    ax.legend(fontsize=7, ncol=2)
    ax_lr.set(xlabel="epoch", ylabel="learning rate", yscale="log")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
