"""hexdesign-evaluate: train a controller for one airframe with sequential halving and measure it."""

from __future__ import annotations

import itertools
import logging
import time

import hydra
import torch
from omegaconf import DictConfig
from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

import hexdesign.config  # noqa: F401
from hexdesign.apps.common import CONFIG_PATH, load_config, run_dir, user_errors_exit, write_json
from hexdesign.apps.written import print_written
from hexdesign.design.build import build_airframe
from hexdesign.evaluation.halving import AirframeEvaluator
from hexdesign.threads import apply_cpu_threads
from hexdesign.viz.training import curves_frame, plot_training_curves

log = logging.getLogger(__name__)


def device_name(device: str) -> str:
    return torch.cuda.get_device_name(torch.device(device)) if device.startswith("cuda") else "cpu"


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="evaluate")
@user_errors_exit
def main(dcfg: DictConfig) -> None:
    cfg = load_config(dcfg)
    apply_cpu_threads(cfg.sim.cpu_threads)
    out = run_dir()
    built = build_airframe(cfg.design, cfg.airframe, repair_seed=cfg.repair_seed)
    evaluator = AirframeEvaluator(cfg.task, cfg.motor, cfg.sim, cfg.ppo, cfg.evaluation)
    p = cfg.evaluation
    untrained = evaluator.measure(built.airframe, None, 1, cfg.baseline_episodes, seed=7)
    # epochs of the batch summed over stages: the bar's total
    total = sum(p.epochs)
    t0 = time.perf_counter()
    steps = itertools.count()
    with tqdm(total=total, desc=f"{cfg.design.name} on {cfg.task.name}", unit="epoch", dynamic_ncols=True) as bar, logging_redirect_tqdm():

        def progress(trainer, stats):
            n = next(steps) + 1
            env_steps = n * trainer.S * trainer.E * cfg.ppo.horizon
            bar.update(1)
            if n % 5 == 0:  # one device-to-host copy for the three numbers
                reward, crossed, missed = torch.stack([stats[k].mean() for k in ("reward", "crossed", "missed")]).tolist()
                bar.set_postfix(runs=trainer.S, reward=f"{reward:.2f}", crossed=f"{crossed:.1f}", missed=f"{missed:.1f}",
                                steps_per_s=f"{env_steps / (time.perf_counter() - t0):.2e}")

        result = evaluator.evaluate(built.airframe, progress)
    summary = {
        "design": cfg.design.name, "task": cfg.task.name, "evaluation": p.name, "device": device_name(cfg.sim.device),
        **result.summary(),
        "untrained": {"task_performance": float(untrained.task_performance[0]), "gates_crossed_mean": float(untrained.gates_crossed[0]),
                      "episodes": untrained.episodes},
        "mass_kg": built.airframe.mass,
    }
    write_json(out / "summary.json", summary)
    if result.policy is not None:
        torch.save(result.policy, out / "policy.pt")
        kept = next(s["seed"] for s in result.seeds if s["kept"])
        ends = list(itertools.accumulate(p.epochs))
        plot_training_curves(result.curves, ends, kept, out / "training_curves.png", f"{cfg.design.name} on {cfg.task.name}")
        curves_frame(result.curves).to_csv(out / "training_curves.csv", index=False)
    log.info(f"{cfg.design.name} on {cfg.task.name}: task performance {result.task_performance:.2f} "
          f"(untrained {summary['untrained']['task_performance']:.2f}), crossed {result.gates_crossed_mean:.2f}, "
          f"missed {result.gates_missed_mean:.2f}, crash rate {result.crash_rate:.2f}, {result.wall_time_s:.0f} s")
    print_written(out)


if __name__ == "__main__":
    main()
