"""Motor poses: spherical positions, (alpha, gamma) thrust axes, spins, and the xz-mirror.

Conventions (DESIGN.md §3): p = r (cos th cos ph, cos th sin ph, sin th); thrust axis
u = R_z(gamma) R_x(alpha) e_z = (sin a sin g, -sin a cos g, cos a); spin s = +1 (CCW) for odd
motor numbers, -1 for even ones. Mirroring about the body xz-plane maps phi -> -phi,
gamma -> 180 deg - gamma, and the alternating numbering flips the spin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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


def mirrored_layout(half: list[MotorAngles]) -> MotorLayout:
    """Full layout from motors 1..m: motor 2m+1-k is the mirror of motor k."""
    return MotorLayout.from_angles(list(half) + [m.mirrored() for m in reversed(half)])
