"""Rotor-speed models as array code (NumPy or torch): the float64 reference step and the motor
fit both call this, so the model is written once outside the warp kernel."""

from __future__ import annotations

import math

from array_api_compat import array_namespace

from hexdesign.sim.config import MotorConfig


def motor_step(n, nd, cmd, lo, hi, motor: MotorConfig, dt: float):
    """One step of the rotor speeds n (rev/s) and their rates nd towards the commands cmd.

    first_order: exact discretisation of dn/dt = (u - n)/tau (tau_up when u > n).
    second_order: semi-implicit Euler of n'' = wn^2 (u - n) - 2 zeta wn n' with |n'| <= rate limit;
    speeds are clamped to [lo, hi] and the rate is zeroed when a limit is hit.
    """
    xp = array_namespace(n)
    if motor.kind == "first_order":
        decay = xp.where(cmd > n, math.exp(-dt / motor.tau_up_s), math.exp(-dt / motor.tau_down_s))
        n = cmd + (n - cmd) * decay
    else:
        ndd = motor.wn_rad_s**2 * (cmd - n) - 2.0 * motor.zeta * motor.wn_rad_s * nd
        nd = xp.clip(nd + dt * ndd, -motor.rate_limit_rps_per_s, motor.rate_limit_rps_per_s)
        n = n + dt * nd
        nd = xp.where((n < lo) | (n > hi), 0.0, nd)
    return xp.minimum(xp.maximum(n, lo), hi), nd
