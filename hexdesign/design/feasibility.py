"""Hover feasibility and the acceleration envelope: linear programs over per-motor thrusts.

At level attitude, with thrusts T in [T_min, T_max] and allocation A (force rows, torque rows),
hover asks for A T = (0, 0, m g, 0, 0, 0); the envelope along a unit direction d is the largest
a >= 0 with A T = (m (a d + g e_z), 0, 0, 0). Gravity is included, so a hovering design has
a = 0 inside its envelope.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from hexdesign.design.airframe import GRAVITY, Airframe

AXES = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}
PLANES = {"x-y": (0, 1), "x-z": (0, 2), "y-z": (1, 2)}


def hover_thrusts(af: Airframe) -> np.ndarray | None:
    """Per-motor thrusts that hover the airframe with zero torque, or None when none exist."""
    a = af.allocation()
    b = np.array([0.0, 0.0, af.mass * GRAVITY, 0.0, 0.0, 0.0])
    # Prefer the least-squares thrusts (evenly shared, as a controller would hover); the LP decides
    # feasibility and supplies a solution when the least-squares one leaves the speed limits.
    t = np.linalg.pinv(a) @ b
    if np.allclose(a @ t, b, atol=1e-9) and np.all(t >= af.thrust_min) and np.all(t <= af.thrust_max):
        return t
    n = af.n_motors  # minimise the largest thrust: variables (T, t_max)
    a_ub = np.hstack([np.eye(n), -np.ones((n, 1))])
    res = linprog(np.r_[np.zeros(n), 1.0], A_ub=a_ub, b_ub=np.zeros(n), A_eq=np.hstack([a, np.zeros((6, 1))]), b_eq=b,
                  bounds=[(af.thrust_min, af.thrust_max)] * n + [(None, None)], method="highs")
    return res.x[:n] if res.status == 0 else None


def is_hover_feasible(af: Airframe) -> bool:
    return hover_thrusts(af) is not None


def max_acceleration(af: Airframe, direction) -> float:
    """Largest acceleration (m/s^2) along `direction` at zero torque; 0 when the design cannot hover."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    n = af.n_motors
    a = af.allocation()
    a_eq = np.hstack([a, np.concatenate([-af.mass * d, np.zeros(3)])[:, None]])
    b_eq = np.array([0.0, 0.0, af.mass * GRAVITY, 0.0, 0.0, 0.0])
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    bounds = [(af.thrust_min, af.thrust_max)] * n + [(0.0, None)]
    res = linprog(cost, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")
    return max(float(res.x[-1]), 0.0) + 0.0 if res.status == 0 else 0.0


def axis_envelope(af: Airframe) -> dict[str, float]:
    """Largest acceleration along each axis; all 0 for a design that cannot hover (whose feasible
    accelerations, if any, need not contain a = 0)."""
    if not is_hover_feasible(af):
        return {k: 0.0 for k in AXES}
    return {k: max_acceleration(af, v) for k, v in AXES.items()}


def planar_envelope(af: Airframe, plane: str, n_directions: int = 72) -> np.ndarray:
    """(n_directions, 2) boundary points a(d) d of the envelope in one coordinate plane."""
    i, j = PLANES[plane]
    if not is_hover_feasible(af):
        return np.zeros((n_directions, 2))
    pts = []
    for t in np.linspace(0.0, 2 * np.pi, n_directions, endpoint=False):
        d = np.zeros(3)
        d[i], d[j] = np.cos(t), np.sin(t)
        pts.append(max_acceleration(af, d) * np.array([np.cos(t), np.sin(t)]))
    return np.array(pts)


def thrust_to_weight(af: Airframe) -> float:
    """Sum of the motors' maximum thrusts over the weight (the usual, orientation-free definition)."""
    return af.n_motors * af.thrust_max / (af.mass * GRAVITY)


def allocation_rank(af: Airframe) -> int:
    return int(np.linalg.matrix_rank(af.allocation(), tol=1e-9))
