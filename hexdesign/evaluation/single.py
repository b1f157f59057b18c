"""`hexdesign-evaluate`'s core: train and measure one airframe, write its summary, policy and curves."""

from __future__ import annotations

import itertools
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import torch
from tqdm import tqdm

from hexdesign import provenance
from hexdesign.design.build import build_airframe
from hexdesign.evaluation.config import changed_from_preset, protocol_label
from hexdesign.evaluation.halving import AirframeEvaluator, EvaluationResult
from hexdesign.files import save_torch, write_csv, write_json
from hexdesign.sim.devices import device_name

log = logging.getLogger(__name__)

@dataclass
class AirframeEvaluation:
    result: EvaluationResult  # the kept policy's measurement
    summary: dict  # what summary.json holds: the result, the untrained baseline, the setting
    files: list[Path]
    mlflow_run_id: str | None = None  # the evaluation's MLflow run (tracking.enabled)

    def line(self) -> str:
        """The evaluation in one line, as the app prints it."""
        r, untrained = self.result, self.summary["untrained"]["task_performance"]
        return (f"{self.summary['design']} on {self.summary['task']}: task performance {r.task_performance:.2f} "
                f"(untrained {untrained:.2f}), crossed {r.gates_crossed_mean:.2f}, missed {r.gates_missed_mean:.2f}, "
                f"crash rate {r.crash_rate:.2f}, {r.wall_time_s:.0f} s")


def progress_bar(bar: tqdm, horizon: int):
    """The per-epoch callback that drives a progress bar: runs, reward, gates and throughput every 5 epochs."""
    t0 = time.perf_counter()
    steps = itertools.count()

    def progress(trainer, stats):
        n = next(steps) + 1
        env_steps = n * trainer.S * trainer.E * horizon
        bar.update(1)
        if n % 5 == 0:  # one device-to-host copy for the three numbers
            reward, crossed, missed = torch.stack([stats[k].mean() for k in ("reward", "crossed", "missed")]).tolist()
            bar.set_postfix(runs=trainer.S, reward=f"{reward:.2f}", crossed=f"{crossed:.1f}", missed=f"{missed:.1f}",
                            steps_per_s=f"{env_steps / (time.perf_counter() - t0):.2e}")

    return progress


# environment-epochs (runs x epochs x environments) beyond which a CPU evaluation is said to take hours or more:
# 20x evaluation=smoke's 921,600 (minutes on 2 cores); quick has 39 million, paper 197 million
CPU_ENV_EPOCHS = 20_000_000


def warn_if_days_on_the_cpu(cfg, designs: int = 1) -> None:
    """The default protocol is the paper's (a GPU's work) and the default device the CPU: a user who names neither
    is told, before hours of training, which protocol is the CPU's (a study: for each of its `designs`)."""
    p = cfg.evaluation
    run_epochs = sum(k * e for k, e in zip([p.seeds, *p.keep[:-1]], p.epochs))  # runs trained in each stage x its epochs
    work = run_epochs * cfg.ppo.envs_per_seed
    if cfg.sim.device.startswith("cpu") and work * designs > CPU_ENV_EPOCHS:
        each = f" for each of up to {designs:,} designs" if designs > 1 else ""
        log.warning("evaluation=%s on the CPU: %s run-epochs of %s environments each%s, hours to days here; evaluation=smoke "
                    "is the CPU's protocol (minutes), sim.device=cuda the GPU's", p.name, f"{run_epochs:,}", f"{cfg.ppo.envs_per_seed:,}", each)


def evaluate_airframe(cfg, out: Path, config_yaml: str | None = None) -> AirframeEvaluation:
    """cfg: an EvaluateConfig. Writes summary.json, render.png and envelope.png (the airframe, as a study's trial
    folder has them), and with a trained policy policy.pt and training_curves.png/csv."""
    from hexdesign.viz.airframe import plot_envelopes, render_airframe
    from hexdesign.viz.training import curves_frame, plot_training_curves

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if cfg.tracking.enabled:
        from hexdesign.tracking.runs import prepare_store

        prepare_store(cfg.tracking)  # a store that cannot serve: refused now, not after the training
    warn_if_days_on_the_cpu(cfg)
    built = build_airframe(cfg.design, cfg.airframe, repair_seed=cfg.repair_seed)
    evaluator = AirframeEvaluator(cfg.task, cfg.motor, cfg.sim, cfg.ppo, cfg.evaluation)
    p = cfg.evaluation
    changed = changed_from_preset(p)  # the command line's changes to the preset, named beside its name
    untrained = evaluator.measure(built.airframe, None, 1, cfg.baseline_episodes, seed=7)
    title = f"{cfg.design.name} on {cfg.task.name}"
    with tqdm(total=sum(p.epochs), desc=title, unit="epoch", dynamic_ncols=True) as bar:  # epochs summed over stages
        # the same run folder resumes from the checkpoint of the last halving boundary
        result = evaluator.evaluate(built.airframe, progress_bar(bar, cfg.ppo.horizon), checkpoint=out / "checkpoint.pt")
    summary = {
        "design": cfg.design.name, "task": cfg.task.name, "evaluation": protocol_label(p, changed), "evaluation_modified": changed,
        "device": device_name(cfg.sim.device),
        **result.to_dict(),
        "untrained": {"task_performance": float(untrained.task_performance[0]), "gates_crossed_mean": float(untrained.gates_crossed[0]),
                      "episodes": untrained.episodes},
        "mass_kg": built.airframe.mass,
        "software": provenance.software(),  # the package set (hexdesign/provenance.py): same set, same CPU result
    }
    files = [render_airframe(built.airframe, cfg.airframe.cage_size_m, cfg.airframe.propeller_radius_m, out / "render.png"),
             plot_envelopes({cfg.design.name: built.airframe}, out / "envelope.png", 36)]
    if result.policy is not None:
        save_torch(result.policy, out / "policy.pt")
        ends = list(itertools.accumulate(p.epochs))
        plot_training_curves(result.curves, ends, result.kept_seed, out / "training_curves.png", title, result)
        write_csv(curves_frame(result.curves), out / "training_curves.csv")
        files += [out / "policy.pt", out / "training_curves.png", out / "training_curves.csv"]
    # last: a summary.json says every file of the result is there (a write refused before it leaves none, and the
    # same command then finishes from the final checkpoint)
    summary["mlflow_run_id"] = None
    files.insert(0, write_json(out / "summary.json", summary))
    run_id = None
    if cfg.tracking.enabled:
        from omegaconf import OmegaConf

        from hexdesign.tracking.runs import log_single_evaluation, run_key, training_context

        def record(rid: str) -> None:  # the evaluation's MLflow run in its summary, before the summary goes to that run
            if summary["mlflow_run_id"] != rid:
                summary["mlflow_run_id"] = rid
                write_json(out / "summary.json", summary)

        kept = {n: out / f for n, f in (("summary", "summary.json"), ("render", "render.png"), ("envelope", "envelope.png"),
                                        ("policy", "policy.pt"), ("curves", "training_curves.png"), ("curves_csv", "training_curves.csv"))}
        context = {**training_context(cfg), "evaluation": summary["evaluation"]}
        # one MLflow run per evaluation: a resumed one, or a finished one run again, continues the run it started (or
        # leaves it as it is, when it FINISHED with this result)
        run_id = log_single_evaluation(cfg.tracking, f"evaluate-{cfg.design.name}", cfg.design, built, result, context=context,
                                       artifacts=kept, config_yaml=config_yaml or OmegaConf.to_yaml(OmegaConf.structured(cfg)),
                                       key=run_key(out, cfg), before_logging=record)
    return AirframeEvaluation(result, summary, files, run_id)
