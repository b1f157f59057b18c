"""hexdesign-fit-motor: fit the second-order rotor model to a flight log; write the motor config to retrain with."""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from hexdesign.apps.common import hexdesign_app, load_config, run_dir
from hexdesign.files import print_written

log = logging.getLogger(__name__)


@hexdesign_app("fit_motor")
def main(dcfg: DictConfig) -> None:
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.sim2real.fit_log import fit_motor_log
    fit = fit_motor_log(load_config(dcfg), run_dir())
    log.info("%s", fit.line())
    out = run_dir().resolve()
    print_written(run_dir(), [str(f) for f in fit.files if out not in Path(f).resolve().parents])  # one a line, as every app


if __name__ == "__main__":
    main()
