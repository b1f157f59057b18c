"""Mass, centre of mass and inertia: cage box + arms (thin rods) + motors (point masses)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexdesign.design.airframe import AirframeConstants
from hexdesign.design.poses import MotorLayout


def closest_point_on_box_surface(point: np.ndarray, half: np.ndarray) -> np.ndarray:
    """The closest point of the box's surface (centred at the origin): where the shortest arm attaches."""
    inside = np.all(np.abs(point) <= half)
    if not inside:
        return np.clip(point, -half, half)
    gap = half - np.abs(point)  # distance to each pair of faces
    axis = int(np.argmin(gap))
    q = point.copy()
    q[axis] = np.copysign(half[axis], point[axis] if point[axis] != 0 else 1.0)
    return q


def arm_segments(layout: MotorLayout, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n,3) attachment points on the cage and (n,3) motor positions."""
    starts = np.array([closest_point_on_box_surface(p, half) for p in layout.positions])
    return starts, layout.positions


def arm_lengths(layout: MotorLayout, cage_size_m) -> np.ndarray:
    a, b = arm_segments(layout, 0.5 * np.asarray(cage_size_m, float))
    return np.linalg.norm(b - a, axis=1)


def point_inertia(mass: float, p: np.ndarray) -> np.ndarray:
    return mass * (np.dot(p, p) * np.eye(3) - np.outer(p, p))


def rod_inertia(mass: float, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Thin uniform rod from a to b, inertia about the origin."""
    d = b - a
    s = np.outer(a, a) + 0.5 * (np.outer(a, d) + np.outer(d, a)) + np.outer(d, d) / 3.0
    return mass * (np.trace(s) * np.eye(3) - s)


def box_inertia(mass: float, size: np.ndarray) -> np.ndarray:
    x, y, z = size
    return mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


@dataclass(frozen=True)
class MassProperties:
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # about the centre of mass
    arm_lengths: np.ndarray


def mass_properties(layout: MotorLayout, c: AirframeConstants) -> MassProperties:
    size = np.asarray(c.cage_size_m, float)
    starts, ends = arm_segments(layout, 0.5 * size)
    lengths = np.linalg.norm(ends - starts, axis=1)
    arm_masses = c.arm_density_kg_per_m * lengths

    masses = [c.cage_mass_kg, *([c.motor_mass_kg] * layout.n_motors), *arm_masses]
    centres = [np.zeros(3), *layout.positions, *(0.5 * (starts + ends))]
    total = float(np.sum(masses))
    com = np.sum([m * x for m, x in zip(masses, centres)], axis=0) / total

    inertia_origin = box_inertia(c.cage_mass_kg, size)
    for p in layout.positions:
        inertia_origin = inertia_origin + point_inertia(c.motor_mass_kg, p)
    for m, a, b in zip(arm_masses, starts, ends):
        inertia_origin = inertia_origin + rod_inertia(m, a, b)
    inertia_com = inertia_origin - point_inertia(total, com)
    return MassProperties(total, com, 0.5 * (inertia_com + inertia_com.T), lengths)
