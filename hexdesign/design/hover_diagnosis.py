"""Why a design cannot hover, in words: which balance of the hover LP fails, and which motor limits bind.

Hover asks for thrusts T in [T_min, T_max] with A T = (0, 0, m g, 0, 0, 0) (feasibility.py). When no
such T exists, two linear programs say why: the closest reachable wrench within the thrust limits
(which force or torque components stay off, and by how much), and the thrusts the balance would
need without the limits (which motors would have to push below T_min or beyond T_max).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from hexdesign.design.airframe import GRAVITY, Airframe
from hexdesign.design.feasibility import hover_thrusts

COMPONENTS = ["force x [N]", "force y [N]", "force z [N]", "torque x [N m]", "torque y [N m]", "torque z [N m]"]


def _closest_wrench(a: np.ndarray, b: np.ndarray, lo: float, hi: float):
    """min ||A T - b||_1 over T in [lo, hi]: the residual per wrench component."""
    m, n = a.shape  # variables: T (n), e+ (m), e- (m); A T - e+ + e- = b
    a_eq = np.hstack([a, -np.eye(m), np.eye(m)])
    res = linprog(np.r_[np.zeros(n), np.ones(2 * m)], A_eq=a_eq, b_eq=b, bounds=[(lo, hi)] * n + [(0, None)] * (2 * m), method="highs")
    return a @ res.x[:n] - b


def _unbounded_need(a: np.ndarray, b: np.ndarray, lo: float, hi: float):
    """Thrusts that balance exactly with the smallest largest excursion outside [lo, hi], or None (no exact balance)."""
    m, n = a.shape  # variables: T free (n), s >= 0: lo - s <= T <= hi + s
    a_ub = np.vstack([np.hstack([-np.eye(n), -np.ones((n, 1))]), np.hstack([np.eye(n), -np.ones((n, 1))])])
    b_ub = np.r_[-lo * np.ones(n), hi * np.ones(n)]
    res = linprog(np.r_[np.zeros(n), 1.0], A_ub=a_ub, b_ub=b_ub, A_eq=np.hstack([a, np.zeros((m, 1))]), b_eq=b,
                  bounds=[(None, None)] * n + [(0, None)], method="highs")
    return res.x[:n] if res.status == 0 else None


def hover_reasons(af: Airframe, tol: float = 1e-7) -> list[str]:
    """Empty for a design that hovers; otherwise one sentence per reason."""
    if hover_thrusts(af) is not None:
        return []
    a = af.allocation()
    b = np.array([0.0, 0.0, af.mass * GRAVITY, 0.0, 0.0, 0.0])
    lo, hi = af.thrust_min, af.thrust_max
    reasons = []
    off = _closest_wrench(a, b, lo, hi)
    bad = [f"{COMPONENTS[i]} off by {off[i]:+.3g}" for i in range(6) if abs(off[i]) > tol * max(1.0, abs(b[2]))]
    if bad:
        reasons.append(f"with every thrust in [{lo:.3g}, {hi:.3g}] N the closest balance to the weight "
                       f"({b[2]:.3g} N up, zero torque) leaves " + ", ".join(bad))
    need = _unbounded_need(a, b, lo, hi)
    rank = int(np.linalg.matrix_rank(a, tol=1e-9))
    if need is None:
        reasons.append(f"no thrusts at all balance it: the motors' forces and torques span {rank} of the 6 wrench directions "
                       "and the hover wrench lies outside them")
    else:
        motors = [f"motor {k + 1} {t:.3g} N ({'below T_min' if t < lo else 'above T_max'})" for k, t in enumerate(need)
                  if t < lo - tol or t > hi + tol]
        if motors:
            reasons.append("an exact balance would need " + ", ".join(motors))
    return reasons or ["the hover LP finds no thrusts within the limits (numerically marginal)"]
