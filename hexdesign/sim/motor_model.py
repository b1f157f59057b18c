"""Rotor-speed models as array code (NumPy or torch): the float64 reference step and the motor
fit both call this, so the model is written once outside the warp kernel. `MOTOR_MODELS` is what
`motor.kind` names: each model's array step and the warp step kernel's branch for it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from array_api_compat import array_namespace

from hexdesign.registry import Registry

if TYPE_CHECKING:
    from hexdesign.sim.config import MotorConfig


def lag_decay(dt: float, tau, discretization: str, xp=math):
    """Per-step decay d of the first-order lag, n <- u + (n - u) d, for a time constant tau (a float, or an
    array with xp its namespace).

    exact: d = exp(-dt/tau), the lag's exact solution over a step with the command held.
    discrete_euler / discrete_rk4: Aerial Gym's use_discrete_approximation, dn/dt = (u - n)/(dt + tau), one
    Euler step (d = 1 - h) or one classical RK4 step (d = 1 - h + h^2/2 - h^3/6 + h^4/24, what its four
    stages give for a linear rate) with h = dt/(dt + tau): slower than the exact lag for the same tau.
    """
    if discretization == "exact":
        return xp.exp(-dt / tau)
    h = dt / (dt + tau)
    if discretization == "discrete_euler":
        return 1.0 - h
    if discretization == "discrete_rk4":
        return 1.0 - h * (1.0 - h * (0.5 - h * (1.0 / 6.0 - h / 24.0)))
    raise ValueError(f"unknown motor discretization {discretization!r}")


def motor_step(n, nd, cmd, lo, hi, motor: MotorConfig, dt: float, tau_scale=None):
    """One step of the rotor speeds n (rev/s) and their rates nd towards the commands cmd.

    first_order: dn/dt = (u - n)/tau (tau_up when u > n), discretised as motor.discretization says
    (lag_decay); tau_scale (per environment, (N, 1)) scales both time constants (domain randomization),
    and for second_order divides wn.
    second_order: semi-implicit Euler of n'' = wn^2 (u - n) - 2 zeta wn n' with |n'| <= rate limit;
    speeds are clamped to [lo, hi] and the rate is zeroed when a limit is hit.
    """
    xp = array_namespace(n)
    n, nd = MOTOR_MODELS.get(motor.kind, "motor.kind").step(n, nd, cmd, lo, hi, motor, dt, tau_scale, xp)
    return xp.minimum(xp.maximum(n, lo), hi), nd


def first_order_step(n, nd, cmd, lo, hi, motor: MotorConfig, dt: float, tau_scale, xp):
    if tau_scale is None:
        up, down = lag_decay(dt, motor.tau_up_s, motor.discretization), lag_decay(dt, motor.tau_down_s, motor.discretization)
    else:
        up = lag_decay(dt, motor.tau_up_s * tau_scale, motor.discretization, xp)
        down = lag_decay(dt, motor.tau_down_s * tau_scale, motor.discretization, xp)
    decay = xp.where(cmd > n, up, down)
    return cmd + (n - cmd) * decay, nd


def second_order_step(n, nd, cmd, lo, hi, motor: MotorConfig, dt: float, tau_scale, xp):
    wn = motor.wn_rad_s if tau_scale is None else motor.wn_rad_s / tau_scale
    ndd = wn**2 * (cmd - n) - 2.0 * motor.zeta * wn * nd
    nd = xp.clip(nd + dt * ndd, -motor.rate_limit_rps_per_s, motor.rate_limit_rps_per_s)
    n = n + dt * nd
    return n, xp.where((n < lo) | (n > hi), 0.0, nd)


# The motor models the warp step kernel implements, each a branch of it (hexdesign.sim.kernels' MOTOR_* constants;
# tests/test_registry.py checks the two lists agree). New dynamics need a branch there as well as an array step
# here: a model is not a plugin point, its parameters are (conf/motor/*.yaml; README, "Extending").
KERNEL_BRANCHES = ("MOTOR_FIRST_ORDER", "MOTOR_SECOND_ORDER")


@dataclass(frozen=True)
class MotorModel:
    step: Callable  # (n, nd, cmd, lo, hi, motor, dt, tau_scale, xp) -> (n, nd) before the clamp to [lo, hi]
    kernel_branch: str  # the name of its branch constant in hexdesign.sim.kernels, which the warp step kernel switches on

    def __post_init__(self):
        if self.kernel_branch not in KERNEL_BRANCHES:
            raise ValueError(f"motor model kernel branch {self.kernel_branch!r}: the warp step kernel has only {', '.join(KERNEL_BRANCHES)}; "
                             "new motor dynamics need a branch in hexdesign/sim/kernels.py (a motor's parameters are a YAML file in conf/motor/)")


MOTOR_MODELS: Registry = Registry("motor model kind")
MOTOR_MODELS.register("first_order", MotorModel(first_order_step, "MOTOR_FIRST_ORDER"))
MOTOR_MODELS.register("second_order", MotorModel(second_order_step, "MOTOR_SECOND_ORDER"))
