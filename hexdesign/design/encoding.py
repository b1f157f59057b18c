"""Design encodings: a design vector xi in [0,1]^dim -> motor poses. `DesignEncoding` is what the study,
the checks and the objective rely on; the mirrored encoding (xi in [0,1]^(5m) -> 2m motor poses symmetric
to the xz-plane) is the paper's, serving the 15-D hexarotor (m = 3) and the 10-D quadrotor (m = 2): the
number of mirrored pairs is the length of `pairs`. A plugin's encoding subclasses DesignEncoding.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from hexdesign.design.poses import MotorAngles, MotorLayout, mirrored_layout
from hexdesign.errors import ConfigError
from hexdesign.validation import vector

PARAMS = ("r_m", "theta_deg", "phi_deg", "alpha_deg", "gamma_deg")


@dataclass
class MotorBounds:
    """Linear range of each encoded parameter of one motor (degrees in config, as DESIGN.md §3)."""

    r_m: List[float] = field(default_factory=lambda: [0.119, 0.25])
    theta_deg: List[float] = field(default_factory=lambda: [-72.0, 72.0])
    phi_deg: List[float] = field(default_factory=lambda: [0.0, 60.0])
    alpha_deg: List[float] = field(default_factory=lambda: [-60.0, 60.0])
    gamma_deg: List[float] = field(default_factory=lambda: [0.0, 360.0])

    def validate(self, prefix: str = "design.pairs[0]") -> None:
        for p in PARAMS:
            lo, hi = vector(f"{prefix}.{p}", getattr(self, p), 2)
            if lo > hi or (p == "r_m" and lo <= 0):
                raise ConfigError(f"{prefix}.{p}", f"must be [low, high] with {'0 < ' if p == 'r_m' else ''}low <= high, got {getattr(self, p)}")

    def lows_highs(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds in SI (m, rad), ordered as PARAMS."""
        lo, hi = [], []
        for p in PARAMS:
            a, b = getattr(self, p)
            scale = 1.0 if p == "r_m" else np.pi / 180.0
            lo.append(a * scale)
            hi.append(b * scale)
        return np.array(lo), np.array(hi)


class DesignEncoding:
    """A design space. Subclasses are dataclasses with `name` and `xi` fields (xi None until a design is
    chosen) that give `dim` and decode xi in `layout`."""

    name: str
    xi: Optional[List[float]]

    @property
    def dim(self) -> int:
        raise NotImplementedError

    def layout(self, xi=None) -> MotorLayout:
        """The motor poses of xi (default: self.xi)."""
        raise NotImplementedError

    def validate_xi(self, xi) -> np.ndarray:
        if xi is None:
            raise ConfigError("design.xi", f"the encoding '{self.name}' needs a design vector of {self.dim} values in [0,1]")
        x = np.asarray(xi, dtype=float)
        if x.shape != (self.dim,):
            raise ConfigError("design.xi", f"expected {self.dim} values for '{self.name}', got {x.size}")
        bad = np.flatnonzero(~np.isfinite(x) | (x < 0.0) | (x > 1.0))
        if bad.size:
            raise ConfigError("design.xi", f"xi[{bad[0]}] = {x[bad[0]]} is outside [0, 1]")
        return x

    def with_xi(self, xi) -> DesignEncoding:
        """The same encoding at design vector xi."""
        return dataclasses.replace(self, xi=list(map(float, xi)))


@dataclass
class MirroredEncoding(DesignEncoding):
    """A design space: motors 1..m are encoded, motor 2m+1-k mirrors motor k."""

    name: str = "hex15"
    pairs: List[MotorBounds] = field(default_factory=list)
    xi: Optional[List[float]] = None

    def validate(self, prefix: str = "design") -> None:
        if not self.pairs:
            raise ConfigError(prefix, f"the encoding '{self.name}' has no motor pairs "
                                      "(a design config lists them; the encoding schema alone is no design)")

    @property
    def dim(self) -> int:
        return len(PARAMS) * len(self.pairs)

    @property
    def n_motors(self) -> int:
        return 2 * len(self.pairs)

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = zip(*(b.lows_highs() for b in self.pairs))
        return np.concatenate(lo), np.concatenate(hi)

    def decode_angles(self, xi) -> list[MotorAngles]:
        x = self.validate_xi(xi)
        lo, hi = self._bounds()
        v = (lo + x * (hi - lo)).reshape(len(self.pairs), len(PARAMS))
        return [MotorAngles(*row) for row in v]

    def encode_angles(self, motors: list[MotorAngles]) -> np.ndarray:
        """Inverse of decode_angles for poses inside the bounds (gamma is taken modulo 360 deg)."""
        lo, hi = self._bounds()
        v = np.array([[m.r, m.theta, m.phi, m.alpha, m.gamma] for m in motors])
        g_lo, g_hi = lo[4::5], hi[4::5]
        v[:, 4] = g_lo + np.mod(v[:, 4] - g_lo, 2 * np.pi)
        v[:, 4] = np.where(v[:, 4] > g_hi + 1e-12, v[:, 4] - 2 * np.pi, v[:, 4])
        return (v.ravel() - lo) / (hi - lo)

    def layout(self, xi=None) -> MotorLayout:
        return mirrored_layout(self.decode_angles(self.xi if xi is None else xi))
