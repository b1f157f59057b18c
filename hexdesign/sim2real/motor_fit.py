"""Fit the second-order rotor model (with rate limiter) to logged commanded vs measured speeds.

The log is a table with columns time_s, motor, command_rps, measured_rps and optionally run; every
(run, motor) series is simulated from its first measured speed with the same model the simulator's
reference uses (hexdesign.sim.motor_model), and scipy's least_squares fits the parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from hexdesign.errors import ConfigError
from hexdesign.files import check_local_file
from hexdesign.sim.config import MotorConfig
from hexdesign.sim.motor_model import motor_step

COLUMNS = ["time_s", "motor", "command_rps", "measured_rps"]
FIT_BOUNDS = ([0.5, 0.02, 1.0], [2000.0, 10.0, 1e7])  # wn_rad_s, zeta, rate_limit_rps_per_s
TAU_BOUNDS = ([1e-4], [5.0])  # the first-order model's time constant, s
MAX_SAMPLE_STEP_S = 0.1  # a log sampled more sparsely cannot show a rotor's response (tens of ms)


@dataclass
class MotorLog:
    """Series padded to one length: (G, T) arrays, with a mask of the real samples."""

    dt: np.ndarray  # (G, T-1) step lengths
    command: np.ndarray  # (G, T)
    measured: np.ndarray  # (G, T)
    mask: np.ndarray  # (G, T) bool
    labels: list  # (run, motor) per series


def load_log(path: str, field: str = "data", speed_max_rps: float | None = None) -> MotorLog:
    """Read and check a log. speed_max_rps: speeds far above it (rpm for rev/s?) are refused as impossible."""
    p = check_local_file(path, field)
    try:
        with open(p, "rb") as f:  # a file object: pandas never resolves the name itself
            df = pd.read_csv(f)
    except OSError as e:
        raise ConfigError(field, f"cannot read {path}: {e.strerror}") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise ConfigError(field, f"{path} is not a readable CSV file ({e})") from None
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise ConfigError(field, f"{path} lacks the columns {missing} (needs {COLUMNS}, optional 'run')")
    if df.empty:
        raise ConfigError(field, f"{path} has a header but no data rows")
    if "run" not in df.columns:
        df["run"] = 0
    for c in COLUMNS:
        bad = pd.to_numeric(df[c], errors="coerce").isna()
        if bad.any():
            raise ConfigError(field, f"{path}: column '{c}' has a missing or non-numeric value at data row {int(np.flatnonzero(bad)[0]) + 1}")
        df[c] = pd.to_numeric(df[c])
        inf = ~np.isfinite(df[c].to_numpy(float))
        if inf.any():
            row = int(np.flatnonzero(inf)[0])
            raise ConfigError(field, f"{path}: column '{c}' has the non-finite value {df[c].iloc[row]} at data row {row + 1}")
    for c in ("command_rps", "measured_rps"):
        neg = np.flatnonzero(df[c].to_numpy(float) < 0)
        if neg.size:
            raise ConfigError(field, f"{path}: column '{c}' has the negative speed {df[c].iloc[neg[0]]} at data row {neg[0] + 1} "
                                     "(speeds are magnitudes in rev/s)")
        if speed_max_rps is not None:
            high = np.flatnonzero(df[c].to_numpy(float) > 2 * speed_max_rps)
            if high.size:
                raise ConfigError(field, f"{path}: column '{c}' has {df[c].iloc[high[0]]} rev/s at data row {high[0] + 1}, over twice "
                                         f"airframe.speed_max_rps = {speed_max_rps:g} (rpm instead of rev/s?)")
    series = []
    for (run, motor), g in df.groupby(["run", "motor"], sort=True):
        t = g["time_s"].to_numpy(float)
        if np.any(np.diff(t) <= 0):
            i = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise ConfigError(field, f"{path}: time_s does not increase for run {run}, motor {motor} (row {g.index[i + 1] + 1})")
        if len(t) < 3:
            raise ConfigError(field, f"{path}: run {run}, motor {motor} has fewer than 3 samples")
        if np.median(np.diff(t)) > MAX_SAMPLE_STEP_S * (1 + 1e-9):
            raise ConfigError(field, f"{path}: run {run}, motor {motor} is sampled every {np.median(np.diff(t)):g} s (median): a rotor's "
                                     f"response lasts tens of milliseconds, so a log needs samples at most {MAX_SAMPLE_STEP_S:g} s apart "
                                     "(time_s in milliseconds?)")
        series.append(((run, motor), t, g["command_rps"].to_numpy(float), g["measured_rps"].to_numpy(float)))
    if all(np.ptp(c) == 0 for _, _, c, _ in series):
        raise ConfigError(field, f"{path}: the commanded speed never changes: the log shows no response to fit")
    T = max(len(s[1]) for s in series)
    G = len(series)
    dt, cmd, meas, mask = np.zeros((G, T - 1)), np.zeros((G, T)), np.zeros((G, T)), np.zeros((G, T), bool)
    for i, (_, t, c, m) in enumerate(series):
        k = len(t)
        dt[i, : k - 1], cmd[i, :k], meas[i, :k], mask[i, :k] = np.diff(t), c, m, True
    return MotorLog(dt, cmd, meas, mask, [s[0] for s in series])


def simulate(log: MotorLog, motor: MotorConfig, lo: float, hi: float) -> np.ndarray:
    """Speeds of every series under the model, from each series' first measured speed."""
    n = log.measured[:, 0].copy()
    nd = np.zeros_like(n)
    out = [n]
    for k in range(log.dt.shape[1]):
        # dt is a per-series column here; the step only needs it elementwise
        n, nd = _step_vec(n, nd, log.command[:, k], lo, hi, motor, log.dt[:, k])
        out.append(n)
    return np.stack(out, axis=1)


def _step_vec(n, nd, cmd, lo, hi, motor, dt):
    """motor_step with one dt per series (padded steps have dt = 0 and leave the state alone)."""
    n_new, nd_new = n.copy(), nd.copy()
    for d in np.unique(dt[dt > 0]):  # logs have a handful of distinct step lengths
        sel = dt == d
        n_new[sel], nd_new[sel] = motor_step(n[sel], nd[sel], cmd[sel], lo, hi, motor, float(d))
    return n_new, nd_new


@dataclass
class FitResult:
    wn_rad_s: float
    zeta: float
    rate_limit_rps_per_s: float
    rmse_rps: float
    tau_s: float
    rmse_first_order_rps: float

    def motor_config(self) -> MotorConfig:
        return MotorConfig(kind="second_order", wn_rad_s=self.wn_rad_s, zeta=self.zeta, rate_limit_rps_per_s=self.rate_limit_rps_per_s)


def _rmse(log, pred):
    return float(np.sqrt(np.mean((pred - log.measured)[log.mask] ** 2)))


def fit_motor(log: MotorLog, lo: float, hi: float) -> FitResult:
    def second(p):
        m = MotorConfig(kind="second_order", wn_rad_s=p[0], zeta=p[1], rate_limit_rps_per_s=p[2])
        return (simulate(log, m, lo, hi) - log.measured)[log.mask]

    slope = np.abs(np.diff(log.measured, axis=1) / np.where(log.dt > 0, log.dt, np.inf))
    rate0 = max(float(np.percentile(slope[log.mask[:, 1:]], 99.5)) * 1.1, 10.0)
    starts = [(wn, z, rate0) for wn in (15.0, 40.0, 100.0) for z in (0.5, 1.0)]
    fits = [(least_squares(second, x0, bounds=FIT_BOUNDS, x_scale="jac", diff_step=1e-3), x0) for x0 in starts]
    best, start = min(fits, key=lambda f: f[0].cost)
    if np.allclose(best.x[:2], start[:2], rtol=1e-6):  # the best fit never left its start: the log did not determine it
        raise ConfigError("data", f"the fit did not move from its start wn_rad_s = {start[0]:g}, zeta = {start[1]:g}: the log does not "
                                  "show a rotor following its commands (command and measured speeds, both in rev/s, time_s in s?)")

    def first(p):
        m = MotorConfig(kind="first_order", tau_up_s=p[0], tau_down_s=p[0])
        return (simulate(log, m, lo, hi) - log.measured)[log.mask]

    fo = min((least_squares(first, [t0], bounds=TAU_BOUNDS) for t0 in (0.02, 0.1)), key=lambda r: r.cost)
    if np.isclose(fo.x[0], TAU_BOUNDS[1][0], rtol=1e-6):
        raise ConfigError("data", f"the first-order fit is pinned at its bound tau_s = {fo.x[0]:g} (of {[TAU_BOUNDS[0][0], TAU_BOUNDS[1][0]]}):"
                                  " the log does not show a rotor following its commands (time_s in s?)")
    wn, zeta, rate = map(float, best.x)
    for i, (name, value) in enumerate((("wn_rad_s", wn), ("zeta", zeta))):  # the rate limit may well be unlimited
        bounds = (FIT_BOUNDS[0][i], FIT_BOUNDS[1][i])
        if np.isclose(value, bounds, rtol=1e-6).any():  # the log did not determine it: not a rotor's response
            raise ConfigError("data", f"the fit is pinned at its bound {name} = {value:g} (of {list(bounds)}): the log does not "
                                      "show a rotor following its commands (command and measured speeds, both in rev/s?)")
    return FitResult(wn, zeta, rate, float(np.sqrt(np.mean(best.fun**2))), float(fo.x[0]), float(np.sqrt(np.mean(fo.fun**2))))
