"""A CPU run prints no GPU or optional-package notices; other output of warp's start still passes."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_warp_and_optuna_start_without_notices():
    code = ("from hexdesign.sim.simulator import init_warp; init_warp(); "
            "import optuna; from optuna._gp import batched_lbfgsb; print('ok')")
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{ROOT / 'plugins'}"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
    assert "Warp" not in r.stderr and "greenlet" not in r.stderr and "Warp" not in r.stdout, r.stderr


def test_the_filter_drops_only_the_greenlet_record():
    import logging

    from hexdesign.quiet import OPTUNA_GREENLET, quiet_optuna_greenlet_notice

    quiet_optuna_greenlet_notice()
    logger = logging.getLogger("optuna._gp.batched_lbfgsb")
    make = lambda msg: logging.LogRecord(logger.name, logging.WARNING, __file__, 1, msg, None, None)
    assert not logger.filter(make(OPTUNA_GREENLET + ", falling back")) and logger.filter(make("another warning"))
