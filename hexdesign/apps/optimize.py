"""hexdesign-optimize: a persistent BO -> CMA-ES study; writes summary.json, history.csv, best_so_far.png."""

from __future__ import annotations

import logging

from omegaconf import DictConfig

from hexdesign.apps.common import hexdesign_app, load_config, run_dir
from hexdesign.files import print_written
from hexdesign.threads import apply_cpu_threads

log = logging.getLogger(__name__)


@hexdesign_app("optimize")
def main(dcfg: DictConfig):
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.optimize.run import evaluate_design, run_study
    cfg = load_config(dcfg)  # refuses a fixed design, a bad role, a device this machine cannot run, ...
    apply_cpu_threads(cfg.sim.cpu_threads)
    if cfg.role == "evaluate":  # one design, as a sweeper's launcher job: its outcome is the job's return value
        return evaluate_design(cfg, run_dir()).to_dict()
    result = run_study(cfg, run_dir(), dcfg=dcfg)
    log.info("%s", result.line)
    log.info("its page: hexdesign-report study_dir=%s", run_dir())
    print_written(run_dir(), result.elsewhere)
    return result.summary


if __name__ == "__main__":
    main()
