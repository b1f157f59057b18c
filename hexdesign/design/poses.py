"""Motor poses: spherical positions, (alpha, gamma) thrust axes, spins, and the xz-mirror.

Conventions (DESIGN.md §3): p = r (cos th cos ph, cos th sin ph, sin th); thrust axis
u = R_z(gamma) R_x(alpha) e_z = (sin a sin g, -sin a cos g, cos a); spin s = +1 (CCW) for odd
motor numbers, -1 for even ones. Mirroring about the body xz-plane maps phi -> -phi,
gamma -> 180 deg - gamma, and the alternating numbering flips the spin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexdesign.errors import ConfigError


@dataclass(frozen=True)
class MotorAngles:
    """One motor's pose in the paper's parameters (SI: metres and radians)."""

    r: float
    theta: float
    phi: float
    alpha: float
    gamma: float

    def mirrored(self) -> MotorAngles:
        return MotorAngles(self.r, self.theta, -self.phi, self.alpha, np.pi - self.gamma)


def spherical_position(r: float, theta: float, phi: float) -> np.ndarray:
    return r * np.array([np.cos(theta) * np.cos(phi), np.cos(theta) * np.sin(phi), np.sin(theta)])


def thrust_axis(alpha: float, gamma: float) -> np.ndarray:
    return np.array([np.sin(alpha) * np.sin(gamma), -np.sin(alpha) * np.cos(gamma), np.cos(alpha)])


def alternating_spins(n: int) -> np.ndarray:
    """Motor 1 CCW (+1), motor 2 CW (-1), ..."""
    return np.where(np.arange(n) % 2 == 0, 1.0, -1.0)


def mirror_points(points: np.ndarray) -> np.ndarray:
    """(x, y, z) -> (x, -y, z) for an (..., 3) array."""
    return points * np.array([1.0, -1.0, 1.0])


@dataclass(frozen=True)
class MotorLayout:
    """Where the motors are and where they push: positions (n,3) m, unit axes (n,3), spins (n,)."""

    positions: np.ndarray
    axes: np.ndarray
    spins: np.ndarray

    @property
    def n_motors(self) -> int:
        return len(self.spins)

    @staticmethod
    def from_angles(motors: list[MotorAngles], spins: np.ndarray | None = None) -> MotorLayout:
        for k, m in enumerate(motors):
            if not (np.isfinite(m.r) and m.r > 0):
                # r < 0 would silently put the motor on the opposite side: a sign typo in an encoding's field
                raise ConfigError("design", f"motor {k + 1} at r = {m.r:g} m: a motor's distance from the centre must be "
                                            "positive (check the encoding's length fields)")
        pos = np.array([spherical_position(m.r, m.theta, m.phi) for m in motors])
        ax = np.array([thrust_axis(m.alpha, m.gamma) for m in motors])
        return MotorLayout(pos, ax, alternating_spins(len(motors)) if spins is None else np.asarray(spins, float))

    def to_angles(self) -> list[MotorAngles]:
        """Each motor's pose back in the paper's parameters, in one canonical range: r >= 0,
        theta in [-90, 90] deg, phi in [0, 360), alpha in [0, 180] (an axis (alpha, gamma) is also
        (-alpha, gamma + 180)), gamma in [0, 360) (0 for a vertical axis, where it is undefined)."""
        out = []
        for p, u in zip(self.positions, self.axes):
            r = float(np.linalg.norm(p))
            theta = float(np.arcsin(np.clip(p[2] / r, -1.0, 1.0))) if r > 0 else 0.0
            phi = float(np.arctan2(p[1], p[0]) % (2 * np.pi)) if np.hypot(p[0], p[1]) > 1e-12 else 0.0
            alpha = float(np.arccos(np.clip(u[2] / np.linalg.norm(u), -1.0, 1.0)))
            gamma = float(np.arctan2(u[0], -u[1]) % (2 * np.pi)) if np.hypot(u[0], u[1]) > 1e-12 else 0.0
            out.append(MotorAngles(r, theta, phi, alpha, 0.0 if np.isclose(gamma, 2 * np.pi) else gamma))
        return out

    def translated(self, translations: np.ndarray) -> MotorLayout:
        return MotorLayout(self.positions + translations, self.axes, self.spins)

    def mirror(self) -> MotorLayout:
        """The xz-mirror image, renumbered so that motor i lands where motor n+1-i was."""
        return MotorLayout(mirror_points(self.positions)[::-1], mirror_points(self.axes)[::-1], -self.spins[::-1])

    def to_json(self) -> list[dict]:
        return [
            {"position_m": p.tolist(), "axis": a.tolist(), "spin": int(s)}
            for p, a, s in zip(self.positions, self.axes, self.spins)
        ]


AXIS_NORM_TOLERANCE = 1e-6


def check_layout(layout: MotorLayout, name: str) -> MotorLayout:
    """Refuse a layout no airframe can be built from, whatever encoding made it (a plugin's included): the shapes,
    finite positions off the centre, unit thrust axes, spins of +-1. The error names the design and the motor."""
    if not isinstance(layout, MotorLayout):
        raise ConfigError("design", f"'{name}': its layout() returned {type(layout).__name__}, not a MotorLayout")
    try:
        pos, ax, spins = (np.asarray(a, float) for a in (layout.positions, layout.axes, layout.spins))
    except (TypeError, ValueError) as e:
        raise ConfigError("design", f"'{name}': positions, axes and spins must be arrays of numbers ({e})") from None
    n = spins.shape[0] if spins.ndim == 1 else -1
    if n < 1 or pos.shape != (n, 3) or ax.shape != (n, 3):
        raise ConfigError("design", f"'{name}' gave positions {pos.shape}, axes {ax.shape} and spins {spins.shape}: "
                                    "expected (n, 3), (n, 3) and (n,) for n >= 1 motors")
    for k in range(n):
        where = f"'{name}': motor {k + 1}"
        if not (np.all(np.isfinite(pos[k])) and np.all(np.isfinite(ax[k]))):
            raise ConfigError("design", f"{where} has a non-finite position {pos[k].tolist()} or axis {ax[k].tolist()}")
        if np.linalg.norm(pos[k]) <= 0:
            raise ConfigError("design", f"{where} sits at the centre (0, 0, 0)")
        if abs(np.linalg.norm(ax[k]) - 1.0) > AXIS_NORM_TOLERANCE:
            raise ConfigError("design", f"{where} has a thrust axis of length {np.linalg.norm(ax[k]):.6g}, not a unit vector")
        if spins[k] not in (-1.0, 1.0):
            raise ConfigError("design", f"{where} has spin {spins[k]:g}: a spin is +1 (CCW) or -1 (CW)")
    return layout


def mirrored_layout(half: list[MotorAngles]) -> MotorLayout:
    """Full layout from motors 1..m: motor 2m+1-k is the mirror of motor k."""
    return MotorLayout.from_angles(list(half) + [m.mirrored() for m in reversed(half)])
