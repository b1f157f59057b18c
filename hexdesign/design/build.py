"""The geometry pipeline: design spec (+ xi) -> motor poses -> repair -> mass properties -> Airframe."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Union

import numpy as np

from hexdesign.design.airframe import Airframe, AirframeConstants
from hexdesign.design.baselines import BaselineDesign
from hexdesign.design.encoding import DesignEncoding
from hexdesign.design.mass import arm_lengths, mass_properties
from hexdesign.design.poses import MotorLayout, check_layout
from hexdesign.errors import ConfigError

if TYPE_CHECKING:
    from hexdesign.design.repair import RepairResult

log = logging.getLogger(__name__)

DesignSpec = Union[DesignEncoding, BaselineDesign]


@dataclass(frozen=True)
class BuiltAirframe:
    airframe: Airframe
    repair: RepairResult
    arm_lengths: np.ndarray


R_SEARCH_M = (1e-4, 10.0)  # motor distances searched for a requested mean arm length


def _cage_exit_radius(design: BaselineDesign, cage_size_m) -> float:
    """The smallest r at which every motor of the baseline lies outside the cage box."""
    half = 0.5 * np.asarray(cage_size_m, float)
    d = np.abs(design.layout_at(1.0).positions)  # motor directions (positions at r = 1)
    with np.errstate(divide="ignore"):
        return float(np.max(np.min(np.where(d > 0, half / d, np.inf), axis=1)))


def radius_for_mean_arm_length(design: BaselineDesign, target_m: float, cage_size_m) -> float:
    """The r at which the baseline's mean arm length (cage surface to motor) equals target_m."""
    from scipy.optimize import brentq  # here, not at import: a config check or --help needs no scipy
    if not np.isfinite(target_m) or target_m <= 0:
        raise ConfigError("design.arm_length_m", f"must be positive, got {target_m}")
    f = lambda r: arm_lengths(design.layout_at(r), cage_size_m).mean() - target_m
    lo, hi = R_SEARCH_M
    if f(lo) * f(hi) <= 0:
        return brentq(f, lo, hi, xtol=1e-12)
    if f(hi) < 0:
        raise ConfigError("design.arm_length_m", f"{target_m} m is impossible for '{design.name}': its mean arm length "
                          f"is at most {f(hi) + target_m:.3g} m (motors at r = {hi:g} m)")
    r_out = _cage_exit_radius(design, cage_size_m)  # below it some motors sit inside the cage
    if r_out >= hi or f(r_out) > 0:
        raise ConfigError("design.arm_length_m", f"{target_m} m is impossible for '{design.name}': with every motor outside "
                          f"the cage its mean arm length is at least {f(min(r_out, hi)) + target_m:.3g} m")
    return brentq(f, r_out, hi, xtol=1e-12)


def check_design(design: DesignSpec, constants: AirframeConstants, needs_xi: bool = True) -> None:
    """Refuse, before any work, a design that cannot be built: an encoding without its design vector, a
    baseline whose requested arm length cannot be reached. Cheap: no repair, no mass properties."""
    if isinstance(design, DesignEncoding):
        if needs_xi or design.xi is not None:
            design.validate_xi(design.xi)
        if int(design.dim) < 1:
            raise ConfigError("design", f"'{design.name}' has no design variables (dim = {design.dim}): nothing to search or decode")
        # a plugin encoding's own fields (a negative radius, say) show in its layout: decoded here at xi (or the middle
        # of the space for a study), so that they are refused before any work rather than at the first proposal
        decoded_layout(design, design.xi if design.xi is not None else np.full(design.dim, 0.5))
    elif design.arm_length_m is not None:
        radius_for_mean_arm_length(design, design.arm_length_m, constants.cage_size_m)
    elif design.xi is not None:
        design.layout()  # refuses the design vector of a fixed design


def decoded_layout(design: DesignEncoding, xi=None) -> MotorLayout:
    """An encoding's layout at xi (default: its own), checked: whatever goes wrong in a plugin's decoding (an error of
    its own, a plain exception, something that is no layout) is one ConfigError naming the design (in a study, the
    failed evaluation's reason)."""
    try:
        layout = design.layout(xi)
    except ConfigError as e:
        if e.field == "design" and not e.problem.startswith("'"):
            raise ConfigError("design", f"'{design.name}': {e.problem}") from None
        raise
    except Exception as e:  # noqa: BLE001 - a plugin's bug, said in one line with the design vector that showed it
        shown = design.xi if xi is None else xi
        at = "no xi" if shown is None else f"xi = {np.round(np.asarray(shown, float), 4).tolist()}"
        raise ConfigError("design", f"'{design.name}': its layout() failed at {at}: {type(e).__name__}: {e}") from None
    return check_layout(layout, design.name)


def design_layout(design: DesignSpec, constants: AirframeConstants) -> MotorLayout:
    if isinstance(design, DesignEncoding):
        return decoded_layout(design)
    if design.arm_length_m is not None:
        layout = design.layout_at(radius_for_mean_arm_length(design, design.arm_length_m, constants.cage_size_m))
    else:
        layout = design.layout()
    return check_layout(layout, design.name)


def build_airframe(design: DesignSpec, constants: AirframeConstants, repair_seed: int = 0) -> BuiltAirframe:
    from hexdesign.design.repair import repair  # fcl and scipy.optimize: only where an airframe is built

    fixed = repair(design_layout(design, constants), constants, seed=repair_seed)
    props = mass_properties(fixed.layout, constants)
    mass, com, inertia = props.mass, props.com, props.inertia
    ov = constants.mass_override.resolved()
    ov.validate()
    if ov.mass_kg is not None:
        mass = float(ov.mass_kg)
    if ov.com_m is not None:
        com = np.asarray(ov.com_m, float)
    if ov.inertia_kgm2 is not None:
        inertia = np.asarray(ov.inertia_kgm2, float)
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
    _say_if_repair_moved_the_arms(design, props.arm_lengths)
    return BuiltAirframe(af, fixed, props.arm_lengths)


ARM_LENGTH_TOLERANCE_M = 5e-4  # a repaired baseline's mean arm length this far from design.arm_length_m is said


def _say_if_repair_moved_the_arms(design: DesignSpec, lengths) -> None:
    """A baseline asked for at a mean arm length so short that its propellers overlap (each other or the cage) is
    pushed out by the repair: it then flies at another arm length than asked, which a warning says (the airframe's
    summary has the lengths it got: `arm_lengths_m`)."""
    if not isinstance(design, BaselineDesign) or design.arm_length_m is None:
        return
    got = float(np.mean(lengths))
    if abs(got - design.arm_length_m) > ARM_LENGTH_TOLERANCE_M:
        log.warning("design.arm_length_m=%g: '%s' would overlap its propellers there; the repair moved its motors out to a "
                    "mean arm length of %.4f m", design.arm_length_m, design.name, got)
