"""Human-designed baselines: motor poses from the paper's table, at an adjustable arm length."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from hexdesign.design.poses import MotorAngles, MotorLayout
from hexdesign.errors import ConfigError
from hexdesign.validation import at_most, finite, positive


@dataclass
class BaselineMotor:
    phi_deg: float = 0.0
    theta_deg: float = 0.0
    alpha_deg: float = 0.0
    gamma_deg: float = 0.0


@dataclass
class BaselineDesign:
    """A fixed airframe. `r_m` is the motors' distance from the body origin (the paper's r).

    `arm_length_m`, when set, overrides `r_m` so that the mean arm length (cage surface to motor,
    as the mass model measures it) equals it: how the paper matches baselines to an optimized design.
    """

    name: str = "planar"
    motors: List[BaselineMotor] = field(default_factory=list)
    r_m: float = 0.14
    arm_length_m: Optional[float] = None
    xi: Optional[List[float]] = None  # always None; present so every design config has the field

    def validate(self, prefix: str = "design") -> None:
        if not self.motors:
            raise ConfigError(prefix, f"'{self.name}' has no motors (a design config lists them; the baseline schema alone is no design)")
        positive(f"{prefix}.r_m", self.r_m)
        at_most(f"{prefix}.r_m", self.r_m, 10.0, "metres from the body origin to a motor")
        if self.arm_length_m is not None:
            positive(f"{prefix}.arm_length_m", self.arm_length_m)
        for i, m in enumerate(self.motors):
            for name in ("phi_deg", "theta_deg", "alpha_deg", "gamma_deg"):
                finite(f"{prefix}.motors[{i}].{name}", getattr(m, name))

    @property
    def n_motors(self) -> int:
        return len(self.motors)

    def layout_at(self, r: float) -> MotorLayout:
        d = np.pi / 180.0
        return MotorLayout.from_angles(
            [MotorAngles(r, m.theta_deg * d, m.phi_deg * d, m.alpha_deg * d, m.gamma_deg * d) for m in self.motors]
        )

    def layout(self, xi=None) -> MotorLayout:
        if xi is not None or self.xi is not None:
            raise ConfigError("design.xi", f"the baseline '{self.name}' is fixed and takes no design vector (use design=hex15 or quad10)")
        if self.r_m <= 0:
            raise ConfigError("design.r_m", f"must be positive, got {self.r_m}")
        return self.layout_at(self.r_m)
