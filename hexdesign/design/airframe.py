"""The airframe value object that flows from geometry through the simulator to evaluation."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

import numpy as np

from hexdesign.design.poses import MotorLayout
from hexdesign.errors import ConfigError
from hexdesign.validation import at_most, non_negative, positive, vector

GRAVITY = 9.81


@dataclass
class MassOverride:
    """CAD values that replace the estimated mass properties (sim-to-real, DESIGN.md §12)."""

    file: Optional[str] = None  # YAML or JSON with any of mass_kg, com_m, inertia_kgm2 (fields below win)
    mass_kg: Optional[float] = None
    com_m: Optional[List[float]] = None
    inertia_kgm2: Optional[Any] = None  # 3x3 nested list (any numbers; checked when the airframe is built)

    def resolved(self) -> MassOverride:
        """The override with the file's values filled in where no field is set."""
        if self.file is None:
            return self
        import yaml

        try:
            with open(self.file) as f:
                data = yaml.safe_load(f) or {}  # JSON is YAML
        except OSError as e:
            raise ConfigError("airframe.mass_override.file", f"cannot read {self.file}: {e.strerror}") from None
        unknown = set(data) - {"mass_kg", "com_m", "inertia_kgm2"}
        if unknown:
            raise ConfigError("airframe.mass_override.file", f"{self.file} has unknown keys {sorted(unknown)}")
        return MassOverride(None, *(getattr(self, k) if getattr(self, k) is not None else data.get(k) for k in ("mass_kg", "com_m", "inertia_kgm2")))

    def validate(self, prefix: str = "airframe.mass_override") -> None:
        """The resolved values (file included): a positive mass, a 3-vector, a symmetric positive-definite inertia."""
        ov = self.resolved()
        if ov.mass_kg is not None:
            positive(f"{prefix}.mass_kg", ov.mass_kg)
        if ov.com_m is not None:
            for i, v in enumerate(vector(f"{prefix}.com_m", ov.com_m, 3)):
                at_most(f"{prefix}.com_m[{i}]", abs(v), 10.0, "metres from the body origin, in size")
        if ov.inertia_kgm2 is not None:
            j = ov.inertia_kgm2
            try:
                m = np.asarray(j, float)
            except (TypeError, ValueError):
                m = np.zeros(0)
            if m.shape != (3, 3) or not np.all(np.isfinite(m)) or not np.allclose(m, m.T) or np.any(np.linalg.eigvalsh(m) <= 0):
                raise ConfigError(f"{prefix}.inertia_kgm2", f"must be a symmetric positive-definite 3x3 matrix, got {j}")


@dataclass
class AirframeConstants:
    """Physical constants shared by all designs (DESIGN.md §5). SI units."""

    cage_size_m: List[float] = field(default_factory=lambda: [0.09, 0.06, 0.09])  # electronics cage box (x, y, z), paper
    cage_mass_kg: float = 0.324  # cage + battery + electronics, solid-box inertia
    motor_mass_kg: float = 0.013  # motor + propeller + duct, point mass
    arm_density_kg_per_m: float = 0.023  # arms: thin rods, cage surface -> motor
    propeller_diameter_m: float = 0.075  # HQProp Duct-T75
    propeller_margin_m: float = 0.001  # added to the propeller radius in the repair cylinders
    airflow_length_factor: float = 4.0  # airflow cylinder length = factor * propeller radius (2 diameters)
    k_f: float = 2.308e-5  # thrust N / (rev/s)^2
    c_q: float = 0.01  # spin drag torque = c_q * thrust (m)
    speed_min_rps: float = 83.0
    speed_max_rps: float = 400.0
    mass_override: MassOverride = field(default_factory=MassOverride)

    def validate(self, prefix: str = "airframe") -> None:
        vector(f"{prefix}.cage_size_m", self.cage_size_m, 3, positive)
        for i, v in enumerate(self.cage_size_m):
            at_most(f"{prefix}.cage_size_m[{i}]", v, 10.0, "metres: the paper's cage is 0.09 x 0.06 x 0.09")
        for name in ("cage_mass_kg", "motor_mass_kg", "propeller_diameter_m", "airflow_length_factor", "k_f", "c_q", "speed_max_rps"):
            positive(f"{prefix}.{name}", getattr(self, name))
        for name in ("arm_density_kg_per_m", "propeller_margin_m", "speed_min_rps"):
            non_negative(f"{prefix}.{name}", getattr(self, name))
        at_most(f"{prefix}.propeller_diameter_m", self.propeller_diameter_m, 1.0, "metres: the HQProp Duct-T75 is 0.075")
        if self.speed_min_rps >= self.speed_max_rps:
            raise ConfigError(f"{prefix}.speed_min_rps", f"must be below speed_max_rps = {self.speed_max_rps}, got {self.speed_min_rps}")

    @property
    def propeller_radius_m(self) -> float:
        return 0.5 * self.propeller_diameter_m

    @property
    def thrust_min_n(self) -> float:
        return self.k_f * self.speed_min_rps**2

    @property
    def thrust_max_n(self) -> float:
        return self.k_f * self.speed_max_rps**2


@dataclass(frozen=True)
class Airframe:
    """A manufacturable airframe with its rigid-body physics. Positions are about the body origin
    (the cage centre); `com` is where the centre of mass lies in that frame."""

    name: str
    layout: MotorLayout
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # 3x3 about the centre of mass, body axes
    k_f: float
    c_q: float
    speed_min_rps: float
    speed_max_rps: float

    @property
    def thrust_min(self) -> float:
        return self.k_f * self.speed_min_rps**2

    @property
    def thrust_max(self) -> float:
        return self.k_f * self.speed_max_rps**2

    @property
    def n_motors(self) -> int:
        return self.layout.n_motors

    def allocation(self) -> np.ndarray:
        """(6, n) map from per-motor thrusts to body force (rows 0-2) and torque about the CoM (3-5)."""
        p = self.layout.positions - self.com
        u = self.layout.axes
        torque = np.cross(p, u) - self.c_q * self.layout.spins[:, None] * u
        return np.vstack([u.T, torque.T])
