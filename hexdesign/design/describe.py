"""A design's thrust directions in words, for reports ("4 of 6 motors point up; motors 2 and 5 tilt their
thrust forward by 38° and 41°"), so a reader can compare it with the paper's description of its optimized
designs (task B: four motors up, two forward) without reading a pose table.

Body frame FLU (x forward, y left, z up; docs/conventions.md). A motor "points up" when its thrust axis is
within `up_deg` of +z; otherwise its tilt is named by the horizontal direction of the thrust (one of eight
sectors: forward, forward-left, ...) or by how that direction sits to the motor's arm (outward, inward or
about the centre, clockwise or counter-clockwise, as in fully actuated hexarotors), whichever groups the
motors more compactly.
"""

from __future__ import annotations

import numpy as np

SECTORS = ["forward", "forward-left", "left", "backward-left", "backward", "backward-right", "right", "forward-right"]


def sector(angle_deg: float) -> str:
    """The compass name of a horizontal direction, angle from +x toward +y (degrees)."""
    return SECTORS[int(np.floor(((angle_deg % 360.0) + 22.5) / 45.0)) % 8]


def arm_relation(thrust_dir_deg: float, arm_dir_deg: float) -> str:
    """How a horizontal thrust direction sits to the motor's arm: outward or inward (within 45° of the arm's
    direction or its opposite), else about the body's centre, clockwise or counter-clockwise seen from above."""
    d = (thrust_dir_deg - arm_dir_deg + 180.0) % 360.0 - 180.0
    if abs(d) < 45.0:
        return "outward"
    if abs(d) > 135.0:
        return "inward"
    return "counter-clockwise" if d > 0 else "clockwise"


def _motors(ks: list[int]) -> str:
    names = [str(k + 1) for k in ks]
    return f"motor {names[0]} tilts its" if len(names) == 1 else "motors " + ", ".join(names[:-1]) + " and " + names[-1] + " tilt their"


def _degrees(values: list[float]) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:.0f}°" if hi - lo < 2.0 else f"{lo:.0f}-{hi:.0f}°"


def describe_layout(layout, up_deg: float = 15.0) -> str:
    """One sentence on where the motors push (see the module docstring): the tilted motors grouped by the
    direction of their thrust, or by how it sits to their arms when that takes fewer groups."""
    axes, pos = np.asarray(layout.axes, float), np.asarray(layout.positions, float)
    n = len(axes)
    tilt = np.degrees(np.arccos(np.clip(axes[:, 2], -1.0, 1.0)))
    heading = np.degrees(np.arctan2(axes[:, 1], axes[:, 0]))
    arm = np.degrees(np.arctan2(pos[:, 1], pos[:, 0]))
    up = [k for k in range(n) if tilt[k] <= up_deg]
    down = [k for k in range(n) if tilt[k] >= 180.0 - up_deg]
    parts = [f"all {n} motors point up (within {up_deg:.0f}° of vertical)" if len(up) == n
             else f"{len(up)} of {n} motors point up (within {up_deg:.0f}°)" if up else f"no motor points up (within {up_deg:.0f}°)"]
    if down:
        parts.append(f"{_motors(down)} thrust down")
    tilted = [k for k in range(n) if up_deg < tilt[k] < 180.0 - up_deg]
    by_sector: dict[str, list[int]] = {}
    by_relation: dict[str, list[int]] = {}
    for k in tilted:
        by_sector.setdefault(sector(heading[k]), []).append(k)
        by_relation.setdefault(arm_relation(heading[k], arm[k]), []).append(k)
    if len(by_sector) <= len(by_relation):  # the shorter telling; on a tie the body direction, what flying the task needs
        groups = list(by_sector.items())
    else:
        groups = [("outward along the arm" if r == "outward" else "inward along the arm" if r == "inward" else f"{r} about the centre", ks)
                  for r, ks in by_relation.items()]
    groups = [(ks, where) for where, ks in groups]
    for ks, where in sorted(groups, key=lambda g: (-len(g[0]), g[0][0])):
        parts.append(f"{_motors(ks)} thrust {where} by {_degrees([tilt[k] for k in ks])}")
    return "; ".join(parts) + "."
