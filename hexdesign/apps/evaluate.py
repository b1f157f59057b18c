"""hexdesign-evaluate: train a controller for one airframe with sequential halving and measure it."""

from __future__ import annotations

import logging

from omegaconf import DictConfig, OmegaConf

from hexdesign.apps.common import hexdesign_app, load_config, run_dir
from hexdesign.files import print_written
from hexdesign.threads import apply_cpu_threads

log = logging.getLogger(__name__)


@hexdesign_app("evaluate")
def main(dcfg: DictConfig) -> None:
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.evaluation.single import evaluate_airframe
    cfg = load_config(dcfg)
    apply_cpu_threads(cfg.sim.cpu_threads)
    ev = evaluate_airframe(cfg, run_dir(), config_yaml=OmegaConf.to_yaml(dcfg, resolve=True))
    log.info("%s", ev.line())
    print_written(run_dir(), [f"MLflow run {ev.mlflow_run_id} in {cfg.tracking.tracking_uri}"] if ev.mlflow_run_id else [])


if __name__ == "__main__":
    main()
