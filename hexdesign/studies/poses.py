"""Motor poses back in the paper's parameters (r, theta, phi, alpha, gamma), for tables."""

from __future__ import annotations

import numpy as np
import pandas as pd


def canonical_deg(angle_deg: float, ndigits: int = 1) -> float:
    """An angle in [0, 360) as displayed: wrapped after rounding, so 359.97 shows as 0.0, never 360.0."""
    r = round(float(angle_deg) % 360.0, ndigits)
    return 0.0 if r >= 360.0 or r == 0.0 else r


def pose_table(layout) -> pd.DataFrame:
    rows = []
    for k, (p, u, s) in enumerate(zip(layout.positions, layout.axes, layout.spins)):
        r = float(np.linalg.norm(p))
        alpha = float(np.degrees(np.arccos(np.clip(u[2], -1, 1))))
        gamma = float(np.degrees(np.arctan2(u[0], -u[1]))) if alpha > 1e-9 else 0.0
        rows.append({"motor": k + 1, "r_m": round(r, 4), "phi_deg": canonical_deg(np.degrees(np.arctan2(p[1], p[0]))),
                     "theta_deg": round(float(np.degrees(np.arcsin(p[2] / r))), 1) + 0.0, "alpha_deg": round(alpha, 1),
                     "gamma_deg": canonical_deg(gamma), "spin": "CCW" if s > 0 else "CW"})
    return pd.DataFrame(rows)
