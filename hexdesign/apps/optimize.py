"""hexdesign-optimize: a persistent BO -> CMA-ES study; writes summary.json, history.csv, best_so_far.png."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import hydra
import pandas as pd
from hydra import compose
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

import hexdesign.config  # noqa: F401
from hexdesign.apps.common import CONFIG_PATH, load_config, run_dir, user_errors_exit, write_json
from hexdesign.apps.written import print_written
from hexdesign.errors import ConfigError
from hexdesign.optimize.fingerprint import check_same_objective, objective_settings
from hexdesign.optimize.objective import AnalyticObjective
from hexdesign.optimize.storage import check_storage
from hexdesign.optimize.study import StudyRunner
from hexdesign.threads import apply_cpu_threads
from hexdesign.validation import validate_tree
from hexdesign.viz.study import plot_best_so_far

log = logging.getLogger(__name__)


class SlowAnalytic(AnalyticObjective):
    def __init__(self, delay_s: float, **kw):
        super().__init__(**kw)
        self.delay_s = delay_s

    def evaluate(self, xs, names=None):
        time.sleep(self.delay_s * len(xs))
        return super().evaluate(xs, names)


def make_objective(cfg, out: Path):
    o = cfg.objective
    dim = cfg.design.dim
    if o.kind == "analytic":
        return SlowAnalytic(o.delay_s, dim=dim, optimum=o.optimum, infeasible_below=o.infeasible_below,
                            nan_above=o.nan_above, raise_above=o.raise_above)
    if o.kind == "airframe":
        from hexdesign.evaluation.halving import AirframeEvaluator
        from hexdesign.optimize.airframe_objective import AirframeObjective

        ev = AirframeEvaluator(cfg.task, cfg.motor, cfg.sim, cfg.ppo, cfg.evaluation)
        return AirframeObjective(cfg.design, cfg.airframe, ev, out / "evaluations", cfg.repair_seed)
    raise ConfigError("objective.kind", f"must be 'airframe' or 'analytic', got '{o.kind}'")


def reference_value(cfg, runner: StudyRunner) -> float | None:
    """Task performance of the reference design, evaluated once per study and cached in it."""
    if cfg.reference_design is None or cfg.objective.kind != "airframe":
        return None
    key = f"reference:{cfg.reference_design}"
    if key not in runner.study.user_attrs:
        from hexdesign.design.build import build_airframe
        from hexdesign.evaluation.halving import AirframeEvaluator

        design = OmegaConf.to_object(compose(config_name="inspect", overrides=[f"design={cfg.reference_design}"])).design
        af = build_airframe(design, cfg.airframe).airframe
        res = AirframeEvaluator(cfg.task, cfg.motor, cfg.sim, cfg.ppo, cfg.evaluation).evaluate(af)
        runner.study.set_user_attr(key, res.task_performance)
    return runner.study.user_attrs[key]


def study_context(cfg) -> dict:
    """What every MLflow run of the study carries, so a filter on the task or protocol finds its trials."""
    from hydra.core.hydra_config import HydraConfig

    choices = HydraConfig.get().runtime.choices if HydraConfig.initialized() else {}
    return {"encoding": cfg.design.name, "task": cfg.task.name, "evaluation": cfg.evaluation.name,
            "ppo": choices.get("ppo", "default"), "objective": cfg.objective.kind}


def _shown(trial) -> str:
    return "none feasible" if trial is None else f"{trial.value:.2f}"


def result_line(best, reference: float | None, reference_design: str | None) -> str:
    """`best 12.30 (trial 7, feasible) vs reference planar -47.60`: the study's result in one line."""
    if best is None:
        head = "no feasible design evaluated"
    else:
        head = f"best {best.value:.2f} (trial {best.number}, feasible)"
    if reference is not None:
        head += f" vs reference {reference_design} {reference:.2f}"
    return head


def history_frame(runner: StudyRunner) -> pd.DataFrame:
    rows = [{"evaluation": i + 1, "trial": t.number, "stage": t.user_attrs.get("stage"), "sampler": t.user_attrs.get("sampler"),
             "task_performance": t.value, "feasible": t.user_attrs.get("feasible", True)}
            for i, t in enumerate(sorted(runner.trials(), key=lambda t: t.datetime_complete))]
    df = pd.DataFrame(rows, columns=["evaluation", "trial", "stage", "sampler", "task_performance", "feasible"])
    # the best feasible design so far (an infeasible design's 0 is not a result); empty before the first
    df["best_so_far"] = df["task_performance"].where(df["feasible"].astype(bool)).cummax().ffill()
    return df


def run_study_driver(cfg, objective, dcfg: DictConfig, out: Path) -> dict:
    """Run (or resume) the study with `objective`, tracked in MLflow; write summary, history and plot."""
    validate_tree(cfg)  # again here: the sweeper builds cfg itself (its jobs check their own devices)
    check_storage(cfg.optimizer.storage, "optimizer.storage")  # before the study is opened (or anything written)
    if cfg.tracking.enabled:
        check_storage(cfg.tracking.tracking_uri, "tracking.tracking_uri", database_only=True)
    out.mkdir(parents=True, exist_ok=True)
    for url in (cfg.optimizer.storage, cfg.tracking.tracking_uri if cfg.tracking.enabled else ""):
        if url.startswith("sqlite:///"):
            Path(url.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    runner = StudyRunner(objective, cfg.optimizer, cfg.design.dim, heartbeat_s=cfg.heartbeat_s)
    check_same_objective(runner.study, objective_settings(dcfg), cfg.optimizer.storage)  # before anything is written
    bar = tqdm(total=sum(s.budget for s in cfg.optimizer.stages), desc=f"study {cfg.optimizer.study_name}", unit="eval",
               dynamic_ncols=True, initial=len(runner.trials()))
    runner.on_result = lambda ev: (bar.update(1), bar.set_postfix(stage=ev.stage, best=_shown(runner.best())))
    tracker = None
    if cfg.tracking.enabled:
        from hexdesign.tracking.mlflow_tracker import MlflowTracker

        tracker = MlflowTracker(cfg.tracking, cfg.optimizer.study_name, runner.study.user_attrs, runner.study.set_user_attr,
                                context=study_context(cfg), config_yaml=OmegaConf.to_yaml(dcfg, resolve=True))
        tracker.log_params({"stages": OmegaConf.to_yaml(dcfg.optimizer.stages)})
        runner.tracker = tracker
    status, reference = "FAILED", None
    try:
        reference = reference_value(cfg, runner)
        with logging_redirect_tqdm():  # the evaluations' log lines above the bar, not through it
            runner.run()
        status = "FINISHED"
    except KeyboardInterrupt:
        status = "KILLED"
        raise
    finally:
        bar.close()
        hist = history_frame(runner)
        hist.to_csv(out / "history.csv", index=False)
        if len(hist):
            plot_best_so_far(hist, out / "best_so_far.png", reference, cfg.reference_design or "")
        if tracker:
            tracker.finish(status, [out / "history.csv", out / "best_so_far.png"])
    best = runner.best()  # the best feasible design
    summary = {
        "study": cfg.optimizer.study_name, "storage": cfg.optimizer.storage,
        "mlflow_parent_run_id": tracker.parent if tracker else None,
        "best_xi": runner.xi_of(best).tolist() if best else None,
        # the best feasible design (an infeasible one scores 0 untrained and is never the result); None when none
        "best_task_performance": best.value if best else None, "best_trial": best.number if best else None,
        "n_evaluations": {s.name: len(runner.counted(s.name)) for s in cfg.optimizer.stages},
        "n_infeasible": int((~hist["feasible"].astype(bool)).sum()) if len(hist) else 0,
        "n_failed": sum(len([t for t in runner.counted(s.name) if t.value is None]) for s in cfg.optimizer.stages),
        "reference": {"design": cfg.reference_design, "task_performance": reference},
    }
    write_json(out / "summary.json", summary)
    log.info(f"{result_line(best, reference, cfg.reference_design)}; evaluations {summary['n_evaluations']}, "
          f"infeasible {summary['n_infeasible']}")
    print_written(out, [f"study {cfg.optimizer.study_name} in {cfg.optimizer.storage}"]
                  + ([f"MLflow runs in {cfg.tracking.tracking_uri}"] if tracker else []))
    return summary


def evaluate_one(cfg, out: Path) -> dict:
    """role=evaluate: one design (design.xi) as a launcher job; returns its outcome for the sweeper."""
    o = make_objective(cfg, out).evaluate([cfg.design.validate_xi(cfg.design.xi)])[0]
    device = cfg.sim.device
    if device.startswith("cuda"):
        import torch

        device = f"{device} ({torch.cuda.get_device_name(torch.device(device))})"
    result = {"value": o.value, "feasible": o.feasible, "metrics": o.metrics, "params": {**o.params, "device": device},
              "artifacts": {k: str(v) for k, v in o.artifacts.items()}, "error": o.error}
    write_json(out / "outcome.json", result)
    return result


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="optimize")
@user_errors_exit
def main(dcfg: DictConfig):
    cfg = load_config(dcfg)  # refuses a fixed design, a bad role, a device this machine cannot run, ...
    apply_cpu_threads(cfg.sim.cpu_threads)
    if cfg.role == "evaluate":
        return evaluate_one(cfg, run_dir())
    out = run_dir()
    return run_study_driver(cfg, make_objective(cfg, out), dcfg, out)


if __name__ == "__main__":
    main()
