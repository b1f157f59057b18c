"""hexdesign-fit-motor: fit the second-order rotor model to a flight log; write the motor config to retrain with."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import hydra
import matplotlib.pyplot as plt
import numpy as np
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig

import hexdesign.config  # noqa: F401
import hexdesign.viz  # noqa: F401
from hexdesign.apps.common import CONFIG_PATH, load_config, run_dir, user_errors_exit, write_json
from hexdesign.design.airframe import AirframeConstants
from hexdesign.sim.config import MotorConfig
from hexdesign.sim2real.motor_fit import check_local_file, fit_motor, load_log, simulate
from hexdesign.validation import at_least

log = logging.getLogger(__name__)


@dataclass
class FitMotorConfig:
    data: str = MISSING  # CSV with time_s, motor, command_rps, measured_rps[, run]
    airframe: AirframeConstants = field(default_factory=AirframeConstants)  # speed limits
    plot_series: int = 4  # series drawn in fit.png

    def validate(self, prefix: str = "") -> None:
        check_local_file(self.data, "data")
        at_least("plot_series", self.plot_series, 1)


ConfigStore.instance().store(name="fit_motor_schema", node=FitMotorConfig)


def plot_fit(log, fitted: MotorConfig, first: MotorConfig, lo, hi, path, n_series: int):
    sims = {"second order (fit)": simulate(log, fitted, lo, hi), "first order (fit)": simulate(log, first, lo, hi)}
    k = min(n_series, len(log.labels))
    fig, axes = plt.subplots(k, 1, figsize=(9, 2.2 * k), sharex=False, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        t = np.concatenate([[0.0], np.cumsum(log.dt[i])])[log.mask[i]]
        ax.plot(t, log.command[i][log.mask[i]], color="0.7", lw=1, label="command")
        ax.plot(t, log.measured[i][log.mask[i]], "k.", ms=2, label="measured")
        for name, sim in sims.items():
            ax.plot(t, sim[i][log.mask[i]], lw=1.2, label=name)
        ax.set(ylabel="rev/s", title=f"run {log.labels[i][0]}, motor {log.labels[i][1]}")
    axes[0, 0].legend(fontsize=7, ncol=4)
    axes[-1, 0].set_xlabel("time since the series start [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="fit_motor")
@user_errors_exit
def main(dcfg: DictConfig) -> None:
    cfg = load_config(dcfg)
    lo, hi = cfg.airframe.speed_min_rps, cfg.airframe.speed_max_rps
    flight_log = load_log(cfg.data, speed_max_rps=hi)
    res = fit_motor(flight_log, lo, hi)
    out = run_dir()
    fitted = res.motor_config()
    first = MotorConfig(kind="first_order", tau_up_s=res.tau_s, tau_down_s=res.tau_s)
    plot_fit(flight_log, fitted, first, lo, hi, out / "fit.png", cfg.plot_series)
    motor_dir = out / "conf" / "motor"
    motor_dir.mkdir(parents=True, exist_ok=True)
    (motor_dir / "fitted.yaml").write_text(
        f"# Fitted by hexdesign-fit-motor to {cfg.data} (RMSE {res.rmse_rps:.2f} rev/s; first order: {res.rmse_first_order_rps:.2f}).\n"
        f"# Retrain with: hexdesign-evaluate 'hydra.searchpath=[file://{out / 'conf'}]' motor=fitted ...\n"
        "defaults:\n  - /schema/motor/motor@_here_\n  - _self_\n\nkind: second_order\n"
        f"wn_rad_s: {res.wn_rad_s:.6g}\nzeta: {res.zeta:.6g}\nrate_limit_rps_per_s: {res.rate_limit_rps_per_s:.6g}\n")
    summary = {**res.__dict__, "series": [list(map(str, labels)) for labels in flight_log.labels], "samples": int(flight_log.mask.sum()),
               "motor_config": str(motor_dir / "fitted.yaml")}
    write_json(out / "summary.json", summary)
    log.info(f"wn {res.wn_rad_s:.2f} rad/s, zeta {res.zeta:.3f}, rate limit {res.rate_limit_rps_per_s:.0f} rev/s^2: "
          f"RMSE {res.rmse_rps:.2f} rev/s (first order, tau {res.tau_s * 1000:.1f} ms: {res.rmse_first_order_rps:.2f})")
    print(f"wrote {out / 'summary.json'}, {out / 'fit.png'}, {motor_dir / 'fitted.yaml'}")


if __name__ == "__main__":
    main()
