"""Repair (paper §III-A step 2): the smallest mirrored motor translations that separate every
propeller airflow cylinder from the others and from the electronics cage.

Penetration depths come from python-fcl (default GJK solver); the minimisation of
sum_i ||dT_i|| subject to zero total penetration is scipy's differential evolution with the
penetration as a nonlinear constraint. Orientations are never changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution

from hexdesign.design.airframe import AirframeConstants
from hexdesign.design.poses import MotorLayout, mirror_points
from hexdesign.errors import RepairFailedError

TOUCH_TOL_M = 1e-6


def frame_with_z(axis: np.ndarray) -> np.ndarray:
    """A rotation matrix whose third column is `axis` (the cylinder's symmetry axis)."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def penetration(a: fcl.CollisionObject, b: fcl.CollisionObject) -> float:
    """Penetration depth (m) between two fcl objects; 0 when they do not overlap."""
    result = fcl.CollisionResult()
    if not fcl.collide(a, b, fcl.CollisionRequest(num_max_contacts=1, enable_contact=True), result):
        return 0.0
    return max((c.penetration_depth for c in result.contacts), default=0.0)


@dataclass(frozen=True)
class RepairResult:
    layout: MotorLayout
    translations: np.ndarray  # (n, 3), m
    max_penetration: float  # remaining, m
    changed: bool
    initial_penetration: float

    def to_json(self) -> dict:
        return {
            "translations_m": self.translations.tolist(),
            "max_penetration_m": self.max_penetration,
            "initial_total_penetration_m": self.initial_penetration,
            "changed": self.changed,
        }


class CollisionScene:
    """The cage box and one airflow cylinder per motor, with mirror-aware pair bookkeeping."""

    def __init__(self, layout: MotorLayout, c: AirframeConstants):
        self.layout = layout
        self.n = layout.n_motors
        self.m = self.n // 2
        radius = c.propeller_radius_m + c.propeller_margin_m
        length = c.airflow_length_factor * c.propeller_radius_m
        self.bounding_radius = float(np.hypot(radius, 0.5 * length))
        self.cage_half = 0.5 * np.asarray(c.cage_size_m, float)
        self.cage = fcl.CollisionObject(fcl.Box(*c.cage_size_m), fcl.Transform())
        self.cylinders = [
            fcl.CollisionObject(fcl.Cylinder(radius, length), fcl.Transform(frame_with_z(u), p))
            for p, u in zip(layout.positions, layout.axes)
        ]
        # Pairs up to the mirror (i, j) ~ (n-1-j, n-1-i), each with the size of its orbit.
        orbit: dict[tuple, int] = {}
        for i in range(self.n):
            orbit[("cage", min(i, self.n - 1 - i))] = 2 if i != self.n - 1 - i else 1
            for j in range(i + 1, self.n):
                mirror = (self.n - 1 - j, self.n - 1 - i)
                orbit[min((i, j), mirror)] = 1 if mirror == (i, j) else 2
        self.pairs = orbit

    def full_translations(self, half: np.ndarray) -> np.ndarray:
        """(m,3) translations of motors 1..m -> (n,3) with the mirrored motors moved mirrored."""
        return np.vstack([half, mirror_points(half)[::-1]])

    def set_translations(self, t: np.ndarray) -> np.ndarray:
        pos = self.layout.positions + t
        for obj, p in zip(self.cylinders, pos):
            obj.setTranslation(p)
        return pos

    def pair_depths(self, t: np.ndarray, pairs=None) -> dict:
        self.set_translations(t)
        out = {}
        for key in self.pairs if pairs is None else pairs:
            a = self.cage if key[0] == "cage" else self.cylinders[key[0]]
            out[key] = penetration(a, self.cylinders[key[1]])
        return out

    def total(self, t: np.ndarray, pairs=None) -> float:
        return sum(self.pairs[k] * d for k, d in self.pair_depths(t, pairs).items())

    def reachable_pairs(self, movable: set, reach: float) -> list:
        """Pairs that could overlap when movable motors shift by at most `reach` per axis."""
        pos = self.layout.positions
        slack = np.sqrt(3.0) * reach
        keep = []
        for key in self.pairs:
            if key[0] == "cage":
                j = key[1]
                gap = np.linalg.norm(pos[j] - np.clip(pos[j], -self.cage_half, self.cage_half))
                moves = slack if self._encoded(j) in movable else 0.0
                if gap <= self.bounding_radius + moves:
                    keep.append(key)
            else:
                i, j = key
                moves = sum(slack for k in (i, j) if self._encoded(k) in movable)
                if np.linalg.norm(pos[i] - pos[j]) <= 2 * self.bounding_radius + moves:
                    keep.append(key)
        return keep

    def _encoded(self, i: int) -> int:
        return i if i < self.m else self.n - 1 - i


def repair(layout: MotorLayout, c: AirframeConstants, seed: int = 0, maxiter: int = 300, popsize: int = 8) -> RepairResult:
    scene = CollisionScene(layout, c)
    zero = np.zeros((layout.n_motors, 3))
    depths = scene.pair_depths(zero)
    initial = sum(scene.pairs[k] * d for k, d in depths.items())
    if max(depths.values(), default=0.0) <= TOUCH_TOL_M:
        return RepairResult(layout, zero, max(depths.values(), default=0.0), False, initial)

    movable = {scene._encoded(k) for key, d in depths.items() if d > TOUCH_TOL_M for k in key if k != "cage"}
    reach = float(np.clip(2.0 * max(depths.values()) + 0.01, 0.02, 0.3))
    rng = np.random.default_rng(seed)
    for _ in range(4):  # widen the search (more motors, larger box) until a feasible repair is found
        idx = sorted(movable)
        pairs = scene.reachable_pairs(movable, reach)

        def expand(v, idx=idx):
            half = np.zeros((scene.m, 3))
            half[idx] = v.reshape(len(idx), 3)
            return scene.full_translations(half)

        def cost(v):
            return 2.0 * np.linalg.norm(v.reshape(-1, 3), axis=1).sum()

        res = differential_evolution(
            cost,
            bounds=[(-reach, reach)] * (3 * len(idx)),
            constraints=NonlinearConstraint(lambda v: scene.total(expand(v), pairs), -np.inf, 0.0),  # noqa: B023  (solved here)
            seed=int(rng.integers(2**31)),
            maxiter=maxiter,
            popsize=popsize,
            tol=1e-7,
            atol=1e-7,
            polish=False,
            init="sobol",
        )
        t = expand(res.x)
        remaining = scene.pair_depths(t)
        worst = max(remaining.values())
        if worst <= TOUCH_TOL_M:
            return RepairResult(layout.translated(t), t, worst, True, initial)
        movable = movable | {scene._encoded(k) for key, d in remaining.items() if d > TOUCH_TOL_M for k in key if k != "cage"}
        reach = min(2.0 * reach, 0.5)
    raise RepairFailedError(f"repair found no collision-free layout (remaining penetration {worst:.2e} m, propellers of "
                            f"{c.propeller_diameter_m:g} m, cage {list(c.cage_size_m)} m): check airframe.propeller_diameter_m and the arms")
