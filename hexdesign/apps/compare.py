"""hexdesign-compare: the optimized airframe against the baselines, repeated trainings, cross-task
evaluation, sensitivity to task variations, figures; tables to CSV/Markdown, everything to MLflow."""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

from hexdesign.apps.common import CONFIG_PATH, load_config, run_dir, user_errors_exit
from hexdesign.files import print_written
from hexdesign.threads import apply_cpu_threads

log = logging.getLogger(__name__)


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="compare")
@user_errors_exit
def main(dcfg: DictConfig) -> None:
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.studies.compare import for_display
    from hexdesign.studies.comparison import run_comparison
    cfg = load_config(dcfg)["compare"]
    apply_cpu_threads(cfg.sim.cpu_threads)
    result = run_comparison(cfg, run_dir(), dcfg)
    log.info("%s", for_display(result.summary).to_string(index=False))
    print_written(run_dir(), [f"MLflow run {result.mlflow_run_id} in {cfg.tracking.tracking_uri}"] if result.mlflow_run_id else [])


if __name__ == "__main__":
    main()
