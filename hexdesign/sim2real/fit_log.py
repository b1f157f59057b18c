"""`hexdesign-fit-motor`'s core: fit the rotor model to a flight log and write the motor config to retrain with."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hexdesign.files import write_summary, write_text
from hexdesign.sim.config import MotorConfig
from hexdesign.sim2real.config import FitMotorConfig
from hexdesign.sim2real.motor_fit import FitResult, fit_motor, load_log


@dataclass
class MotorFit:
    fit: FitResult
    motor_config: Path  # conf/motor/fitted.yaml under the run directory
    files: list[Path]

    def line(self) -> str:
        r = self.fit
        return (f"wn {r.wn_rad_s:.2f} rad/s, zeta {r.zeta:.3f}, rate limit {r.rate_limit_rps_per_s:.0f} rev/s^2: "
                f"RMSE {r.rmse_rps:.2f} rev/s (first order, tau {r.tau_s * 1000:.1f} ms: {r.rmse_first_order_rps:.2f})")


def fitted_motor_yaml(cfg: FitMotorConfig, res: FitResult, conf_dir: Path) -> str:
    """The motor option file (`motor=fitted`), saying where it came from and how to retrain with it."""
    return (f"# Fitted by hexdesign-fit-motor to {cfg.data} (RMSE {res.rmse_rps:.2f} rev/s; first order: {res.rmse_first_order_rps:.2f}).\n"
            f"# Retrain with: hexdesign-evaluate 'hydra.searchpath=[file://{conf_dir}]' motor=fitted ...\n"
            "defaults:\n  - /schema/motor/motor@_here_\n  - _self_\n\nkind: second_order\n"
            f"wn_rad_s: {res.wn_rad_s:.6g}\nzeta: {res.zeta:.6g}\nrate_limit_rps_per_s: {res.rate_limit_rps_per_s:.6g}\n")


def fit_motor_log(cfg: FitMotorConfig, out: Path) -> MotorFit:
    """Write fit.png, conf/motor/fitted.yaml and summary.json into out."""
    from hexdesign.viz.motor_fit import plot_fit

    out = Path(out)
    lo, hi = cfg.airframe.speed_min_rps, cfg.airframe.speed_max_rps
    log = load_log(cfg.data, speed_max_rps=hi)
    res = fit_motor(log, lo, hi)
    out.mkdir(parents=True, exist_ok=True)
    first = MotorConfig(kind="first_order", tau_up_s=res.tau_s, tau_down_s=res.tau_s)
    plot_fit(log, res.motor_config(), first, lo, hi, out / "fit.png", cfg.plot_series)
    motor_dir = out / "conf" / "motor"
    motor_dir.mkdir(parents=True, exist_ok=True)
    write_text(motor_dir / "fitted.yaml", fitted_motor_yaml(cfg, res, out / "conf"))
    summary = {**res.__dict__, "series": [list(map(str, label)) for label in log.labels], "samples": int(log.mask.sum()),
               "motor_config": str(motor_dir / "fitted.yaml")}
    write_summary(out, summary)
    return MotorFit(res, motor_dir / "fitted.yaml", [out / "summary.json", out / "fit.png", motor_dir / "fitted.yaml"])
