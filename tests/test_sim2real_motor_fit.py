import json
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from hexdesign import provenance
from hexdesign.sim.config import MotorConfig
from hexdesign.sim2real.motor_fit import MotorLog, fit_motor, load_log, simulate

TRUE = MotorConfig(kind="second_order", wn_rad_s=55.0, zeta=0.75, rate_limit_rps_per_s=2500.0)


def synthetic_log(path, noise=1.0, seed=0, runs=2, motors=2):
    rng = np.random.default_rng(seed)
    rows = []
    for run in range(runs):
        for motor in range(motors):
            t = np.arange(0, 2.4, 0.005)
            cmd = np.repeat(rng.uniform(90, 390, len(t) // 60 + 1), 60)[: len(t)]
            one = MotorLog(np.diff(t)[None], cmd[None], np.full((1, len(t)), 150.0), np.ones((1, len(t)), bool), [(run, motor)])
            n = simulate(one, TRUE, 83, 400)[0] + rng.normal(0, noise, len(t))
            rows += [dict(time_s=a, motor=motor, command_rps=b, measured_rps=c, run=run) for a, b, c in zip(t, cmd, n)]
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


def test_fit_recovers_known_parameters_from_a_noisy_simulated_log(tmp_path):
    res = fit_motor(load_log(synthetic_log(tmp_path / "log.csv")), 83, 400)
    assert res.wn_rad_s == pytest.approx(55.0, rel=0.05)
    assert res.zeta == pytest.approx(0.75, rel=0.05)
    assert res.rate_limit_rps_per_s == pytest.approx(2500.0, rel=0.05)
    assert res.rmse_rps < 1.3  # about the noise
    assert res.rmse_first_order_rps > 2 * res.rmse_rps  # the first-order model cannot follow the rate limit


def run_fit(tmp_path, data):
    return subprocess.run([sys.executable, "-m", "hexdesign.apps.fit_motor", f"data={data}", f"hydra.run.dir={tmp_path}/out"],
                          capture_output=True, text=True, timeout=300)


def test_fit_motor_app_writes_summary_plot_and_a_motor_config(tmp_path):
    from hexdesign.checked_config import app_config
    from hexdesign.sim2real.fit_log import fit_motor_log

    fit_motor_log(app_config("fit_motor", [f"data={synthetic_log(tmp_path / 'log.csv', runs=1)}"]), tmp_path / "out")
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["software"] == provenance.software()  # every app's result names its packages
    for k in ["wn_rad_s", "zeta", "rate_limit_rps_per_s", "rmse_rps", "rmse_first_order_rps"]:
        assert k in s
    assert (tmp_path / "out" / "fit.png").stat().st_size > 10_000
    yaml = (tmp_path / "out" / "conf" / "motor" / "fitted.yaml").read_text()
    assert "kind: second_order" in yaml and "wn_rad_s" in yaml
    # the written config composes as a motor option with its folder on Hydra's search path, as its header says
    from tests.conftest import compose_cfg

    searchpath = re.search(r"'(hydra\.searchpath=\[file://.*\])'", yaml).group(1)
    cfg = compose_cfg("evaluate", [searchpath, "motor=fitted"])
    assert cfg.motor.kind == "second_order" and abs(cfg.motor.wn_rad_s - s["wn_rad_s"]) < 1e-3 * s["wn_rad_s"]


@pytest.mark.parametrize("content,needle", [
    ("time_s,motor,command_rps\n0,0,100\n", "lacks the columns ['measured_rps']"),
    ("time_s,motor,command_rps,measured_rps\n0,0,100,100\n0.01,0,100,101\n0.005,0,100,102\n", "time_s does not increase"),
    ("time_s,motor,command_rps,measured_rps\n0,0,100,100\n0.01,0,,101\n0.02,0,100,102\n", "missing or non-numeric"),
])
def test_bad_logs_fail_with_a_clear_message(tmp_path, content, needle):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    r = run_fit(tmp_path, f)
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out" / "summary.json").exists()


def test_a_missing_file_is_named(tmp_path):
    r = run_fit(tmp_path, tmp_path / "nope.csv")
    assert r.returncode == 2 and "no such file" in r.stderr


@pytest.mark.parametrize("change,says", [
    (lambda d: d.assign(time_s=d.time_s * 1000), "is sampled every 5 s (median)"),  # milliseconds in time_s
    (lambda d: d.assign(measured_rps=150.0), "the log does not show a rotor following its commands"),  # a rotor that never responds
])
def test_a_fit_the_log_does_not_determine_is_refused(tmp_path, change, says):
    """A log with its times in milliseconds fitted 'wn 15.00 rad/s, zeta 1.000' (the optimizer's start, never left) and a
    first-order tau of 5 s (its bound), wrote conf/motor/fitted.yaml and exited 0."""
    from hexdesign.errors import ConfigError

    change(pd.read_csv(synthetic_log(tmp_path / "log.csv", runs=1, motors=1))).to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(ConfigError) as e:
        fit_motor(load_log(str(tmp_path / "bad.csv")), 83, 400)
    assert e.value.field == "data" and says in str(e.value), str(e.value)
