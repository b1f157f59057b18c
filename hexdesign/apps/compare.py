"""hexdesign-compare: the optimized airframe against the baselines, repeated trainings, cross-task
evaluation, sensitivity to task variations, figures; tables to CSV/Markdown, everything to MLflow."""

from __future__ import annotations

import logging

from omegaconf import DictConfig

from hexdesign.apps.common import hexdesign_app, load_config, run_dir
from hexdesign.files import print_written
from hexdesign.threads import apply_cpu_threads

log = logging.getLogger(__name__)


@hexdesign_app("compare")
def main(dcfg: DictConfig) -> None:
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.studies.comparison import run_comparison
    from hexdesign.studies.tables import for_display
    cfg = load_config(dcfg)["compare"]
    apply_cpu_threads(cfg.sim.cpu_threads)
    result = run_comparison(cfg, run_dir(), dcfg)
    log.info("%s", for_display(result.summary).to_string(index=False))
    print_written(run_dir(), [f"MLflow run {result.mlflow_run_id} in {cfg.tracking.tracking_uri}"] if result.mlflow_run_id else [])


if __name__ == "__main__":
    main()
