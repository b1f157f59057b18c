"""hexdesign-play policy=<policy.pt | MLflow run id>: a kept policy flown on a task (hexdesign.viz.play)."""

from __future__ import annotations

import logging

from omegaconf import DictConfig

from hexdesign.apps.common import hexdesign_app, load_config, run_dir
from hexdesign.files import print_written
from hexdesign.threads import apply_cpu_threads

log = logging.getLogger(__name__)


@hexdesign_app("play")
def main(dcfg: DictConfig) -> None:
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.viz.play import play
    cfg = load_config(dcfg)
    apply_cpu_threads(cfg.sim.cpu_threads)
    result = play(cfg, run_dir())
    s = result.summary
    ended = ", ".join(f"{rule} {n}" for rule, n in s["ended_by"].items())
    log.info(f"{cfg.design.name} on {cfg.task.name}, {cfg.episodes} episodes: task performance {s['task_performance_mean']:.2f}, "
          f"crossed {s['gates_crossed_mean']:.2f}, missed {s['gates_missed_mean']:.2f}, crash rate {s['crash_rate']:.2f}; "
          f"episodes ended by {ended}")
    log.info("%s", result.episodes.to_string(index=False))
    print_written(run_dir())


if __name__ == "__main__":
    main()
