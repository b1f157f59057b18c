"""The geometry pipeline: design spec (+ xi) -> motor poses -> repair -> mass properties -> Airframe."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np
from scipy.optimize import brentq

from hexdesign.design.airframe import Airframe, AirframeConstants
from hexdesign.design.baselines import BaselineDesign
from hexdesign.design.encoding import MirroredEncoding
from hexdesign.design.mass import arm_lengths, mass_properties
from hexdesign.design.repair import RepairResult, repair
from hexdesign.errors import ConfigError

DesignSpec = Union[MirroredEncoding, BaselineDesign]


@dataclass(frozen=True)
class BuiltAirframe:
    airframe: Airframe
    repair: RepairResult
    arm_lengths: np.ndarray


def _numeric(x) -> bool:
    try:
        np.asarray(x, float)
        return True
    except (TypeError, ValueError):
        return False


def radius_for_mean_arm_length(design: BaselineDesign, target_m: float, cage_size_m) -> float:
    """The r at which the baseline's mean arm length (cage surface to motor) equals target_m."""
    if target_m <= 0:
        raise ConfigError("design.arm_length_m", f"must be positive, got {target_m}")
    f = lambda r: arm_lengths(design.layout_at(r), cage_size_m).mean() - target_m
    return brentq(f, 1e-4, 10.0, xtol=1e-12)


def design_layout(design: DesignSpec, constants: AirframeConstants):
    if isinstance(design, BaselineDesign) and design.arm_length_m is not None:
        return design.layout_at(radius_for_mean_arm_length(design, design.arm_length_m, constants.cage_size_m))
    return design.layout()


def build_airframe(design: DesignSpec, constants: AirframeConstants, repair_seed: int = 0) -> BuiltAirframe:
    fixed = repair(design_layout(design, constants), constants, seed=repair_seed)
    props = mass_properties(fixed.layout, constants)
    mass, com, inertia = props.mass, props.com, props.inertia
    ov = constants.mass_override.resolved()
    if ov.mass_kg is not None:
        if ov.mass_kg <= 0:
            raise ConfigError("airframe.mass_override.mass_kg", f"must be positive, got {ov.mass_kg}")
        mass = float(ov.mass_kg)
    if ov.com_m is not None:
        com = np.asarray(ov.com_m, float)
        if com.shape != (3,):
            raise ConfigError("airframe.mass_override.com_m", f"must be 3 values, got {ov.com_m}")
    if ov.inertia_kgm2 is not None:
        inertia = np.asarray(ov.inertia_kgm2, float) if _numeric(ov.inertia_kgm2) else np.zeros(0)
        if inertia.shape != (3, 3) or not np.allclose(inertia, inertia.T) or np.any(np.linalg.eigvalsh(inertia) <= 0):
            raise ConfigError("airframe.mass_override.inertia_kgm2", f"must be a symmetric positive-definite 3x3 matrix, got {ov.inertia_kgm2}")
    af = Airframe(
        name=design.name,
        layout=fixed.layout,
        mass=mass,
        com=com,
        inertia=inertia,
        k_f=constants.k_f,
        c_q=constants.c_q,
        speed_min_rps=constants.speed_min_rps,
        speed_max_rps=constants.speed_max_rps,
    )
    return BuiltAirframe(af, fixed, props.arm_lengths)
