"""Renders of an airframe (cage, arms, propeller disks, thrust arrows) and its acceleration envelope."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

import hexdesign.viz  # noqa: F401  (selects the Agg backend)
from hexdesign.design.feasibility import PLANES, planar_envelope
from hexdesign.design.mass import arm_segments
from hexdesign.design.repair import frame_with_z

VIEWS = {"perspective": (25, -60), "top": (90, -90), "front": (0, 0)}


def _box_faces(size):
    h = 0.5 * np.asarray(size)
    c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    idx = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return [c[i] for i in idx]


def draw_airframe(ax, airframe, cage_size_m, propeller_radius_m: float):
    lay = airframe.layout
    ax.add_collection3d(Poly3DCollection(_box_faces(cage_size_m), facecolor="0.7", edgecolor="0.3", alpha=0.5))
    starts, ends = arm_segments(lay, 0.5 * np.asarray(cage_size_m))
    t = np.linspace(0, 2 * np.pi, 40)
    for k, (a, b, u, s) in enumerate(zip(starts, ends, lay.axes, lay.spins)):
        ax.plot(*np.c_[a, b], color="0.2", lw=2)
        r = frame_with_z(u)
        ring = b[:, None] + propeller_radius_m * (r[:, :1] * np.cos(t) + r[:, 1:2] * np.sin(t))
        ax.add_collection3d(Poly3DCollection([ring.T], facecolor="tab:blue" if s > 0 else "tab:green", alpha=0.35))
        ax.quiver(*b, *(0.08 * u), color="tab:orange", lw=2, arrow_length_ratio=0.3)
        ax.text(*(b + 0.02 * u), str(k + 1), fontsize=8)
    lim = 1.1 * max(0.1, np.abs(lay.positions).max() + propeller_radius_m)
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(-lim, lim), xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    ax.set_box_aspect((1, 1, 1))


def render_airframe(airframe, cage_size_m, propeller_radius_m: float, path: Path) -> Path:
    """Three views; blue disks spin CCW, green CW; orange arrows are thrust directions."""
    fig = plt.figure(figsize=(13, 4.5))
    for i, (title, (elev, azim)) in enumerate(VIEWS.items()):
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        draw_airframe(ax, airframe, cage_size_m, propeller_radius_m)
        ax.view_init(elev=elev, azim=azim)
        ax.set_title(title)
    fig.suptitle(f"{airframe.name}: {airframe.mass:.3f} kg")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_envelopes(airframes: dict, path: Path, n_directions: int = 72) -> Path:
    """Acceleration-limit projections (x-y, x-z, y-z) of one or more airframes, gravity included."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.3))
    names = ["x", "y", "z"]
    for ax, plane in zip(axes, PLANES):
        i, j = PLANES[plane]
        for label, af in airframes.items():
            pts = planar_envelope(af, plane, n_directions)
            closed = np.vstack([pts, pts[:1]])
            ax.plot(closed[:, 0], closed[:, 1], label=label)
        ax.plot(0, 0, "k+")
        ax.set(xlabel=f"a_{names[i]} [m/s²]", ylabel=f"a_{names[j]} [m/s²]", title=f"{plane} projection", aspect="equal")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
