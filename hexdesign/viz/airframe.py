"""Renders of an airframe (cage, arms, propeller disks, thrust arrows) and its acceleration envelope."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

import hexdesign.viz  # noqa: F401  (selects the Agg backend)
from hexdesign.design.feasibility import PLANES, is_hover_feasible, planar_envelope
from hexdesign.design.hover_diagnosis import hover_reasons
from hexdesign.design.mass import arm_segments
from hexdesign.design.repair import frame_with_z
from hexdesign.files import save_figure

# view name -> (elevation, azimuth, the axis pointing at the viewer: its ticks would pile up, so it has none)
VIEWS = {"perspective": (25, -60, None), "top (looking down)": (90, -90, "z"), "front (looking along -x)": (0, 0, "x")}
MARKS = [Patch(facecolor="0.7", edgecolor="0.3", alpha=0.5, label="cage"), Line2D([], [], color="0.2", lw=2, label="arm"),
         Patch(facecolor="tab:blue", alpha=0.35, label="propeller disc, CCW"), Patch(facecolor="tab:green", alpha=0.35, label="propeller disc, CW"),
         Line2D([], [], color="tab:orange", lw=2, label="thrust direction"), Line2D([], [], ls="", marker="$1$", color="k", label="motor number")]


def _box_faces(size):
    h = 0.5 * np.asarray(size)
    c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    idx = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return [c[i] for i in idx]


def draw_airframe(ax, airframe, cage_size_m, propeller_radius_m: float, rotation=None, thrust_fraction=None, arrow_m: float = 0.08):
    """The airframe on a 3D axis, body frame, or turned by `rotation` (body to world, 3x3) about the centre of
    the cage; thrust arrows `arrow_m` long, or `arrow_m` x each motor's thrust as a fraction of its maximum."""
    lay = airframe.layout
    rot = np.eye(3) if rotation is None else np.asarray(rotation, float)
    turn = lambda pts: pts @ rot.T  # rows of points
    ax.add_collection3d(Poly3DCollection([turn(f) for f in _box_faces(cage_size_m)], facecolor="0.7", edgecolor="0.3", alpha=0.5))
    starts, ends = arm_segments(lay, 0.5 * np.asarray(cage_size_m))
    lengths = np.full(lay.n_motors, arrow_m) if thrust_fraction is None else arrow_m * np.asarray(thrust_fraction, float)
    t = np.linspace(0, 2 * np.pi, 40)
    for k, (a, b, u, s) in enumerate(zip(turn(starts), turn(ends), turn(lay.axes), lay.spins)):
        ax.plot(*np.c_[a, b], color="0.2", lw=2)
        r = frame_with_z(u)
        ring = b[:, None] + propeller_radius_m * (r[:, :1] * np.cos(t) + r[:, 1:2] * np.sin(t))
        ax.add_collection3d(Poly3DCollection([ring.T], facecolor="tab:blue" if s > 0 else "tab:green", alpha=0.35))
        if lengths[k] > 0:
            ax.quiver(*b, *(lengths[k] * u), color="tab:orange", lw=2, arrow_length_ratio=0.3)
        ax.text(*(b + 0.02 * u), str(k + 1), fontsize=8)
    lim = 1.1 * max(0.1, np.abs(lay.positions).max() + propeller_radius_m)
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(-lim, lim), xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    ax.set_box_aspect((1, 1, 1))
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4, prune="both"))  # no ticks at the corners, where two axes meet


def render_airframe(airframe, cage_size_m, propeller_radius_m: float, path: Path) -> Path:
    """Three views; blue disks spin CCW, green CW; orange arrows are thrust directions (legend below)."""
    fig = plt.figure(figsize=(12, 4.8))
    for i, (title, (elev, azim, facing)) in enumerate(VIEWS.items()):
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        draw_airframe(ax, airframe, cage_size_m, propeller_radius_m)
        ax.view_init(elev=elev, azim=azim)
        if facing is not None:
            getattr(ax, f"set_{facing}ticks")([])
            getattr(ax, f"set_{facing}label")("")
        ax.set_title(title)
    title = f"Airframe {airframe.name}: {airframe.mass:.3f} kg, " + ("hovers" if is_hover_feasible(airframe) else "cannot hover")
    if not is_hover_feasible(airframe):  # why, in the figure itself: the first reason of the hover diagnosis
        title += "\n" + textwrap.shorten(hover_reasons(airframe)[0], 150, placeholder=" ...")
    fig.suptitle(title, fontsize=11)
    fig.legend(handles=MARKS, loc="lower center", ncol=len(MARKS), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 0.93))
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_envelopes(airframes: dict, path: Path, n_directions: int = 72) -> Path:
    """Acceleration-limit projections (x-y, x-z, y-z) of one or more airframes, gravity included.

    A design that cannot hover has no envelope: it is named in the legend as such, and a figure of
    only such designs says so in every panel. A design with no acceleration at all in a plane (the planar
    hexarotor's thrust is all along z: x-y needs a tilt) is a point there, marked and said in words; a flat envelope
    (a segment along z) is drawn at the figure's scale across, not on an axis of zero width."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.6))
    names = ["x", "y", "z"]
    hovers = {label: is_hover_feasible(af) for label, af in airframes.items()}
    envelopes = {plane: {label: planar_envelope(af, plane, n_directions) for label, af in airframes.items() if hovers[label]}
                 for plane in PLANES}
    scale = max((float(np.abs(pts).max()) for env in envelopes.values() for pts in env.values()), default=0.0) or 1.0
    flat = 1e-9 * scale  # the linear programs' rounding: 1e-15 m/s² across a segment
    for ax, plane in zip(axes, PLANES):
        i, j = PLANES[plane]
        points = []
        for k, label in enumerate(airframes):
            if not hovers[label]:
                ax.plot([], [], color=f"C{k % 10}", ls=":", label=f"{label}: cannot hover, no envelope")
                continue
            pts = envelopes[plane][label]
            if np.abs(pts).max() <= flat:  # nothing to accelerate with in this plane at level attitude
                ax.plot([], [], color=f"C{k % 10}", label=label)
                ax.plot(0, 0, "o", color=f"C{k % 10}", ms=9, mfc="none", mew=2)
                points.append(label)
                continue
            closed = np.vstack([pts, pts[:1]])
            ax.plot(closed[:, 0], closed[:, 1], color=f"C{k % 10}", label=label)
        ax.plot(0, 0, "k+", label="zero acceleration (hover)")
        if not any(hovers.values()):
            why = hover_reasons(next(iter(airframes.values())))[0]
            ax.text(0.5, 0.62, "cannot hover: " + textwrap.fill(why, 36), transform=ax.transAxes, ha="center", va="center",
                    color="tab:red", fontsize=8)
        extent = np.abs(np.vstack([np.zeros((1, 2)), *envelopes[plane].values()])).max(0)
        span = 1.1 * (extent.max() if extent.max() > flat else scale)
        if extent[0] <= flat:
            ax.set_xlim(-span, span)
        if extent[1] <= flat:
            ax.set_ylim(-span, span)
        ax.set(xlabel=f"a_{names[i]} [m/s²]", ylabel=f"a_{names[j]} [m/s²]", aspect="equal")
        if points:  # said in the title, where no line of the panel runs under it
            tilt = "\n(thrust all along z: it must tilt to accelerate sideways)" if plane == "x-y" else ""
            ax.set_title(f"{plane} plane\n{textwrap.fill(', '.join(points), 44)}: no acceleration at level attitude{tilt}", fontsize=9)
        else:
            ax.set_title(f"{plane} plane")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper left")
    fig.suptitle("Acceleration envelope at zero torque (gravity included), level attitude")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
