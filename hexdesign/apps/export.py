"""hexdesign-export run=<policy.pt or MLflow run id>: ONNX + C99 policy with normalization folded in."""

from __future__ import annotations

import logging

from omegaconf import DictConfig

from hexdesign.apps.common import hexdesign_app, load_config, run_dir
from hexdesign.files import print_written

log = logging.getLogger(__name__)


@hexdesign_app("export")
def main(dcfg: DictConfig) -> None:
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.sim2real.deploy import export_policy
    cfg = load_config(dcfg)
    log.info("%s", export_policy(cfg, run_dir()).line(cfg.tolerance))
    print_written(run_dir())


if __name__ == "__main__":
    main()
