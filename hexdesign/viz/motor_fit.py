"""fit.png: logged rotor speeds against the fitted second- and first-order models, one panel per series."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

import hexdesign.viz  # noqa: F401  (the project's matplotlib settings)
from hexdesign.files import save_figure
from hexdesign.sim.config import MotorConfig
from hexdesign.sim2real.motor_fit import simulate


def plot_fit(log, fitted: MotorConfig, first: MotorConfig, lo, hi, path, n_series: int):
    sims = {"second order (fit)": simulate(log, fitted, lo, hi), "first order (fit)": simulate(log, first, lo, hi)}
    k = min(n_series, len(log.labels))
    fig, axes = plt.subplots(k, 1, figsize=(9, 2.2 * k), sharex=False, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        t = np.concatenate([[0.0], np.cumsum(log.dt[i])])[log.mask[i]]
        ax.plot(t, log.command[i][log.mask[i]], color="0.7", lw=1, label="command")
        ax.plot(t, log.measured[i][log.mask[i]], "k.", ms=2, label="measured")
        for name, sim in sims.items():
            ax.plot(t, sim[i][log.mask[i]], lw=1.2, label=name)
        ax.set(ylabel="rev/s", title=f"run {log.labels[i][0]}, motor {log.labels[i][1]}")
    axes[0, 0].legend(fontsize=7, ncol=4)
    axes[-1, 0].set_xlabel("time since the series start [s]")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
