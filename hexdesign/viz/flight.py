"""Figures and an animation of a policy's flights (`hexdesign.evaluation.flight.Flight`): paths seen from
the top and the side with the gates, body attitude, rotor commands and speeds over time, and one
episode animated with the airframe drawn as it is, thrust arrows scaled by each rotor's thrust."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation
from matplotlib.lines import Line2D
from scipy.spatial.transform import Rotation

import hexdesign.viz  # noqa: F401  (selects the Agg backend)
from hexdesign.errors import WriteFailedError
from hexdesign.files import os_error, save_figure
from hexdesign.viz.airframe import MARKS, draw_airframe

VIEWS = {"top view": (0, 1), "side view": (0, 2)}  # title -> the world axes drawn (x, y) and (x, z)
AXIS = "xyz"


def _gates(flight, episode: int) -> np.ndarray:
    """The distinct gates an episode flew to, in order."""
    g = flight.gate[episode, : int(flight.steps[episode]) + 1]
    keep = np.r_[True, np.any(np.abs(np.diff(g, axis=0)) > 1e-6, axis=1)]
    return g[keep]


def _draw_gates(ax, gates: np.ndarray, size: float, j: int, **kw) -> None:
    """Gates are squares facing +x: seen from the top or the side, a segment across axis j."""
    for g in gates:
        ax.plot([g[0], g[0]], [g[j] - size / 2, g[j] + size / 2], color="0.3", lw=3, solid_capstyle="butt", **kw)


def episode_label(flight, e: int) -> str:
    end = "crashed" if flight.crashed[e] else f"{flight.steps[e] * flight.dt_s:.1f} s"
    return f"episode {e}: {flight.crossed[e]:.0f} crossed, {flight.missed[e]:.0f} missed, {end}"


MAX_TO_SCALE = 4.0  # a view whose spans differ more than this is drawn stretched (a 66 m track is 1.5 m wide)


def plot_paths(flight, gate_size_m: float, path: Path, subject: str = "") -> Path:
    """Every episode from the top (x-y) and the side (x-z), its gates, start and end; `subject` (design on task,
    policy) in the title. A view to scale where its spans allow, else stretched and titled so."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 8))
    for ax, (title, (i, j)) in zip(axes, VIEWS.items()):
        for e in range(flight.episodes):
            n = int(flight.steps[e]) + 1
            p = flight.pos[e, :n]
            color = f"C{e % 10}"
            ax.plot(p[:, i], p[:, j], color=color, lw=1.5, label=episode_label(flight, e))
            ax.plot(p[0, i], p[0, j], "o", color=color, ms=5)
            ax.plot(p[-1, i], p[-1, j], "x" if flight.crashed[e] else "s", color=color, ms=7)
            _draw_gates(ax, _gates(flight, e), gate_size_m, j, alpha=0.5)
        spans = [max(float(np.ptp(np.concatenate([flight.pos[e, : int(flight.steps[e]) + 1, k] for e in range(flight.episodes)]))),
                     gate_size_m) for k in (i, j)]
        to_scale = max(spans) / min(spans) <= MAX_TO_SCALE
        ax.set(xlabel=f"{AXIS[i]} [m]", ylabel=f"{AXIS[j]} [m]", title=title if to_scale else f"{title} (axes not to scale)")
        if to_scale:
            ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    marks = [Line2D([], [], color="0.3", lw=3, label=f"gate ({gate_size_m:g} m, faces +x)"),
             Line2D([], [], ls="", marker="o", color="k", label="start"), Line2D([], [], ls="", marker="s", color="k", label="end"),
             Line2D([], [], ls="", marker="x", color="k", label="crash")]
    axes[0].legend(fontsize=7, loc="best")
    axes[1].legend(handles=marks, fontsize=7, loc="best", ncol=2)
    fig.suptitle(f"{flight.episodes} episodes of the policy (deterministic actions){': ' + subject if subject else ''}")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def attitude_deg(quat: np.ndarray) -> np.ndarray:
    """(..., 4) x y z w quaternions -> (..., 3) roll, pitch, yaw [deg] (yaw-pitch-roll, intrinsic z-y-x)."""
    flat = quat.reshape(-1, 4)
    ypr = Rotation.from_quat(flat).as_euler("ZYX", degrees=True)
    return ypr[:, ::-1].reshape(*quat.shape[:-1], 3)


def plot_attitude(flight, path: Path) -> Path:
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    for e in range(flight.episodes):
        n = int(flight.steps[e]) + 1
        att = attitude_deg(flight.quat[e, :n])
        for k, ax in enumerate(axes):
            ax.plot(flight.time_s(e), att[:, k], color=f"C{e % 10}", lw=1.2, label=episode_label(flight, e) if k == 0 else None)
    for ax, name in zip(axes, ("roll", "pitch", "yaw")):
        ax.set(ylabel=f"{name} [deg]")
        ax.grid(alpha=0.3)
    axes[-1].set(xlabel="time [s]")
    axes[0].legend(fontsize=7)
    fig.suptitle("Body attitude (yaw-pitch-roll of body to world)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_motors(flight, episode: int, n_max: float, path: Path) -> Path:
    """One panel per rotor: the commanded speed (what the policy asked) and the rotor's speed (what the motor model gave)."""
    m = flight.speed.shape[-1]
    ncols = 3 if m > 4 else 2
    nrows = -(-m // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4 * ncols, 2.8 * nrows + 0.6), sharex=True, sharey=True, squeeze=False)
    n = int(flight.steps[episode])
    t = flight.time_s(episode)
    for k, ax in enumerate(axes.ravel()):
        if k >= m:
            ax.set_visible(False)
            continue
        ax.step(t[:n], flight.command[episode, :n, k], where="post", color="tab:red", lw=1.0, ls="--", label="command")
        ax.plot(t, flight.speed[episode, : n + 1, k], color="tab:blue", lw=1.4, label="rotor speed")
        ax.axhline(n_max, color="0.5", lw=0.8, ls=":", label="speed limit")
        ax.set(title=f"motor {k + 1}", ylabel="speed [rev/s]", xlabel="time [s]" if k >= m - ncols else "")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Rotor speed commands and speeds, {episode_label(flight, episode)}")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def frame_steps(steps: int, dt_s: float, fps: int, speed: float, max_frames: int) -> np.ndarray:
    """The simulation steps shown: `speed` x real time at `fps`, at most `max_frames` (then faster), the last included."""
    every = max(1, int(round(speed / (fps * dt_s))), -(-(steps + 1) // max_frames))
    shown = np.arange(0, steps + 1, every)
    return shown if shown[-1] == steps else np.r_[shown, steps]


def mp4_available() -> bool:
    return animation.writers.is_available("ffmpeg")


def writer_for(kind: str, fps: int):
    """(writer, suffix): MP4 through ffmpeg when asked or when `auto` finds it, else a GIF through Pillow."""
    if kind in ("mp4", "auto") and mp4_available():
        return animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"]), ".mp4"
    if kind == "mp4":
        raise RuntimeError("ffmpeg is not installed (apt-get install ffmpeg), so no MP4: use animation=gif")
    return animation.PillowWriter(fps=fps), ".gif"


def animate_episode(flight, episode: int, airframe, constants, gate_size_m: float, path: Path, fps: int = 20, speed: float = 1.0,
                    max_frames: int = 200, kind: str = "auto", dpi: int = 80) -> tuple[Path, int, float]:
    """One episode: the airframe at its attitude with thrust arrows (left), its path so far from the top and the
    side (right). Returns (file, frames, seconds per frame)."""
    writer, suffix = writer_for(kind, fps)
    path = Path(path).with_suffix(suffix)
    n = int(flight.steps[episode])
    shown = frame_steps(n, flight.dt_s, fps, speed, max_frames)
    pos, quat, rps = flight.pos[episode], flight.quat[episode], flight.speed[episode]
    thrust = (rps / airframe.speed_max_rps) ** 2  # k_f n^2 as a fraction of the rotor's maximum thrust
    gates = _gates(flight, episode)
    fig = plt.figure(figsize=(12, 4.8))
    ax3d = fig.add_subplot(1, 3, 1, projection="3d")
    flat = [fig.add_subplot(1, 3, 2), fig.add_subplot(1, 3, 3)]
    trails, dots = [], []
    for ax, (title, (i, j)) in zip(flat, VIEWS.items()):
        _draw_gates(ax, gates, gate_size_m, j)
        ax.plot(pos[: n + 1, i], pos[: n + 1, j], color="0.8", lw=1, label="whole episode")
        trails.append(ax.plot([], [], color="tab:red", lw=1.8, label="flown so far")[0])
        dots.append(ax.plot([], [], "o", color="tab:red", ms=6)[0])
        lo, hi = pos[: n + 1].min(0) - gate_size_m, pos[: n + 1].max(0) + gate_size_m
        lo, hi = np.minimum(lo, gates.min(0) - gate_size_m), np.maximum(hi, gates.max(0) + gate_size_m)
        ax.set(xlim=(lo[i], hi[i]), ylim=(lo[j], hi[j]), xlabel=f"{AXIS[i]} [m]", ylabel=f"{AXIS[j]} [m]", title=title, aspect="equal")
        ax.grid(alpha=0.3)
    flat[0].plot([], [], color="0.3", lw=3, label="gate")
    flat[0].legend(fontsize=7, loc="best")
    arrow = Line2D([], [], color="tab:orange", lw=2, label="thrust (length: share of the rotor's maximum)")
    fig.legend(handles=[*MARKS[:4], arrow], loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 0.93))

    def draw(k: int):
        t = shown[k]
        ax3d.cla()
        rot = Rotation.from_quat(quat[t]).as_matrix()
        draw_airframe(ax3d, airframe, constants.cage_size_m, constants.propeller_radius_m, rotation=rot, thrust_fraction=thrust[t], arrow_m=0.12)
        ax3d.view_init(elev=20, azim=-60)
        ax3d.set_title("attitude and thrust (world axes, centred)", fontsize=9)
        for (i, j), trail, dot in zip(VIEWS.values(), trails, dots):
            trail.set_data(pos[: t + 1, i], pos[: t + 1, j])
            dot.set_data([pos[t, i]], [pos[t, j]])
        fig.suptitle(f"{airframe.name}: t = {t * flight.dt_s:5.2f} s of {n * flight.dt_s:.2f} s, {episode_label(flight, episode)}")
        return trails + dots

    t0 = time.perf_counter()
    partial = path.with_name(f".{path.stem}.partial{suffix}")  # renamed when whole: a cut-off movie plays as if complete
    try:
        with writer.saving(fig, str(partial), dpi):
            for k in range(len(shown)):
                draw(k)
                writer.grab_frame()
    except BaseException as e:
        partial.unlink(missing_ok=True)
        plt.close(fig)
        # Ctrl-C reaches ffmpeg too (the terminal's process group): its exit status 255 replaced the KeyboardInterrupt
        if isinstance(e, KeyboardInterrupt) or isinstance(e.__context__, KeyboardInterrupt) or \
                (isinstance(e, subprocess.CalledProcessError) and e.returncode in (255, -signal.SIGINT)):
            raise KeyboardInterrupt from None
        if isinstance(e, Exception) and (cause := os_error(e)) is not None:  # a full disk: named as the movie, not its partial
            raise WriteFailedError(path, cause) from e
        raise
    os.replace(partial, path)
    seconds = time.perf_counter() - t0
    plt.close(fig)
    return path, len(shown), seconds / len(shown)
