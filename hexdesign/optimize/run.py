"""`hexdesign-optimize`'s core: run (or resume) a design study and write what it found.

`run_study` drives a StudyRunner with the config's objective (or the one given: the sweeper's launcher
jobs), tracked in MLflow, and writes summary.json, history.csv and best_so_far.png; `evaluate_design`
is one design of a study evaluated alone (role=evaluate, a launcher job), written as outcome.json.
"""

from __future__ import annotations

import gc
import logging
import os
import socket
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from hexdesign import interrupts, provenance
from hexdesign.files import machine_refused_write, refused_write, write_csv, write_json
from hexdesign.optimize import study as study_module
from hexdesign.optimize.faults import start_gate
from hexdesign.optimize.fingerprint import check_same_objective, check_same_software, objective_defaults, objective_settings, study_software
from hexdesign.optimize.history import history_frame, result_line, shown
from hexdesign.optimize.ledger import process_age_s
from hexdesign.optimize.objective import Outcome
from hexdesign.optimize.objectives import make_objective
from hexdesign.optimize.reference import reference_value
from hexdesign.optimize.storage import check_storage
from hexdesign.optimize.study import StudyRunner
from hexdesign.validation import validate_tree

log = logging.getLogger(__name__)


@dataclass
class StudyResult:
    summary: dict  # what summary.json holds: the best feasible design, evaluations per stage, the reference
    line: str  # the result in one line: best vs reference, evaluations, infeasible
    files: list[Path]
    elsewhere: list[str]  # what was written outside the run directory: the study's storage, MLflow


def study_context(cfg) -> dict:
    """What every MLflow run of the study carries, so a filter on the task or protocol finds its trials."""
    from hexdesign.tracking.runs import training_context

    return {"encoding": cfg.design.name, **training_context(cfg), "objective": cfg.objective.kind}


def _prepare_storages(cfg) -> None:
    """Refuse a damaged or unreachable storage before the study is opened (or anything written); make SQLite folders."""
    check_storage(cfg.optimizer.storage, "optimizer.storage")
    if cfg.tracking.enabled:
        check_storage(cfg.tracking.tracking_uri, "tracking.tracking_uri", database_only=True)
    for url in (cfg.optimizer.storage, cfg.tracking.tracking_uri if cfg.tracking.enabled else ""):
        if url.startswith("sqlite:///"):
            folder = Path(url.removeprefix("sqlite:///")).parent
            if not folder.exists():  # said, so that a mistyped folder is seen where it was made
                log.info(f"made the folder {folder.resolve()} for {url}")
            folder.mkdir(parents=True, exist_ok=True)


def run_study(cfg, out: Path, objective=None, dcfg: DictConfig | None = None) -> StudyResult:
    """cfg: an OptimizeConfig; objective: what evaluates the designs (default: the one objective.kind builds);
    dcfg: the composed config it came from (stored in MLflow, fingerprinted; default: cfg's own fields)."""
    validate_tree(cfg)  # again here: the sweeper builds cfg itself (its jobs check their own devices)
    # this worker's time budget, counted from its process's start (imports and config included: a Slurm job's --time is)
    deadline = study_module.clock() - process_age_s() + cfg.stop_after_s if cfg.stop_after_s else None
    dcfg = OmegaConf.structured(cfg) if dcfg is None else dcfg
    out = Path(out)
    start_gate()  # the chaos benchmark's spare workers wait here, the study not yet opened
    _prepare_storages(cfg)
    out.mkdir(parents=True, exist_ok=True)
    if cfg.objective.kind == "airframe":  # what each design's evaluation costs on this device, said before the first
        from hexdesign.evaluation.single import warn_if_days_on_the_cpu

        warn_if_days_on_the_cpu(cfg, designs=sum(s.budget for s in cfg.optimizer.stages))
    objective = make_objective(cfg, out) if objective is None else objective
    # feasible_only's hover check, here where the designs are drawn (a launcher's jobs evaluate them elsewhere)
    feasible = getattr(objective, "feasible_design", None) or (make_objective(cfg, out).feasible_design if cfg.optimizer.feasible_only else None)
    runner = StudyRunner(objective, cfg.optimizer, cfg.design.dim, heartbeat_s=cfg.heartbeat_s, feasible=feasible, deadline=deadline)
    check_same_objective(runner.study, objective_settings(dcfg), cfg.optimizer.storage, objective_defaults(dcfg))  # before anything is written
    runner.software_id = check_same_software(runner.study, cfg.optimizer.on_software_change, cfg.optimizer.storage)
    bar = tqdm(total=sum(s.budget for s in cfg.optimizer.stages), desc=f"study {cfg.optimizer.study_name}", unit="eval",
               dynamic_ncols=True, initial=len(runner.trials()))
    runner.on_result = lambda ev: (bar.update(1), bar.set_postfix(stage=ev.stage, best=shown(runner.best())))
    tracker = None
    if cfg.tracking.enabled:
        from hexdesign.tracking.mlflow_tracker import MlflowTracker

        tracker = MlflowTracker(cfg.tracking, cfg.optimizer.study_name, runner.study.user_attrs, runner.study.set_user_attr,
                                context=study_context(cfg), config_yaml=OmegaConf.to_yaml(dcfg, resolve=True), claim_once=runner.ledger.once)
        tracker.log_params({"stages": OmegaConf.to_yaml(dcfg.optimizer.stages)})
        runner.tracker = tracker
    status, reference, t_start = "FAILED", None, time.perf_counter()
    files = [out / "history.csv"]
    interrupted, failed = False, False
    try:
        reference = reference_value(cfg, runner.study, out, tracker)
        runner.run()
        status = "PAUSED" if runner.paused else "FINISHED"
    except KeyboardInterrupt:
        # raised again after the bookkeeping below: by then the interrupted frames are gone, and with them any
        # database connection Ctrl-C caught mid-transaction (its lock would block the bookkeeping for minutes)
        status, interrupted = "KILLED", True
    except BaseException:
        failed = True  # the files below are then best effort: a full disk must not hide the first write it refused
        raise
    finally:
        with interrupts.deferred():  # a Ctrl-C from here on waits for the bookkeeping, then ends the app as usual
            if interrupted:
                gc.collect()
            bar.close()
            best_effort("the run time", record_run_time, runner.study, time.perf_counter() - t_start, cfg.sim.device, status)
            if failed:
                best_effort("history.csv and best_so_far.png", _write_history, runner, out, files, reference, cfg)
            else:
                hist = _write_history(runner, out, files, reference, cfg)
            if tracker:  # a paused study's parent run ends KILLED (MLflow has no paused), tagged study_state=paused
                best_effort("the MLflow run's end", tracker.finish, "KILLED" if status == "PAUSED" else status,
                            [out / "history.csv", out / "best_so_far.png"], status.lower())
    if interrupted:
        raise KeyboardInterrupt
    with interrupts.deferred():
        return _summarize(cfg, out, runner, tracker, hist, reference, files)


def _write_history(runner: StudyRunner, out: Path, files: list, reference, cfg):
    """history.csv and best_so_far.png of the study so far; the history."""
    hist = history_frame(runner)
    write_csv(hist, out / "history.csv")
    if len(hist):
        from hexdesign.viz.study import plot_best_so_far

        files.append(plot_best_so_far(hist, out / "best_so_far.png", reference, cfg.reference_design or ""))
    return hist


def _summarize(cfg, out: Path, runner: StudyRunner, tracker, hist, reference, files: list) -> StudyResult:
    """summary.json and the result line of a study run that ended (finished or paused)."""
    best = runner.best()  # the best feasible design
    summary = {
        "study": cfg.optimizer.study_name, "storage": cfg.optimizer.storage,
        # what a design's value is (airframe: its trained task performance; analytic, fidelity: a stand-in formula of xi)
        "objective": cfg.objective.kind, "encoding": cfg.design.name,
        "mlflow_parent_run_id": tracker.parent if tracker else None,
        "best_xi": runner.xi_of(best).tolist() if best else None,
        # the best feasible design (an infeasible one scores 0 untrained and is never the result); None when none
        "best_task_performance": best.value if best else None, "best_trial": best.number if best else None,
        "n_evaluations": {s.name: len(runner.counted(s.name)) for s in cfg.optimizer.stages},
        "n_infeasible": int((~hist["feasible"].astype(bool)).sum()) if len(hist) else 0,
        "n_failed": sum(len([t for t in runner.counted(s.name) if t.value is None]) for s in cfg.optimizer.stages),
        "reference": {"design": cfg.reference_design, "task_performance": reference},
        "paused": runner.paused,  # stopped at stop_after_s with stages unfinished: the same command resumes
        **runner.search_report(),  # feasible_only's rejected draws (never in a budget)
        # the package set of this run, and every set that has run the study (id -> versions; history.csv's software column)
        "software": provenance.software(), "software_sets": study_software(runner.study),
    }
    summary["cost"] = study_cost(runner.study, summary)
    if tracker and tracker.parent:
        tracker.client.log_metric(tracker.parent, "n_rejected", float(sum(summary["n_rejected"].values())))
    files.insert(0, write_json(out / "summary.json", summary))
    line = (f"{result_line(best, reference, cfg.reference_design)}; evaluations {summary['n_evaluations']}, "
            f"infeasible {summary['n_infeasible']}, rejected before evaluation {sum(summary['n_rejected'].values())}")
    if runner.paused:
        line += f"; paused at stop_after_s={cfg.stop_after_s:g}: the same command resumes"
    elsewhere = [f"study {cfg.optimizer.study_name} in {cfg.optimizer.storage}"]
    elsewhere += [f"MLflow runs in {cfg.tracking.tracking_uri}"] if tracker else []
    return StudyResult(summary, line, files, elsewhere)


def best_effort(what: str, fn, *args):
    """Bookkeeping after a study's run (its wall time, the MLflow run's end) that must not hide how the run ended:
    a failure is one warning; the study itself is in its storage either way."""
    try:
        return fn(*args)
    except Exception as e:  # noqa: BLE001 - reported, never raised over the run's own outcome
        why = refused_write(e) or f"{type(e).__name__}: {str(e).splitlines()[0][:200]}"  # SQLite's reason, not optuna's guess
        log.warning("could not record %s (%s); the study in its storage is intact", what, why)
        return None


RUN_TIME = "run_time:"  # study user attributes, one per run of the study (worker, visit): its wall time and device


def record_run_time(study, wall_s: float, device: str, status: str) -> None:
    """Add this run's wall time to the study (a key of its own: concurrent workers never overwrite each other)."""
    key = f"{RUN_TIME}{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"
    study.set_user_attr(key, {"wall_s": round(wall_s, 1), "device": device, "status": status, "ended": time.strftime("%Y-%m-%dT%H:%M:%S")})


def study_cost(study, summary: dict) -> dict:
    """What the study has cost over all its runs (GPU visits, workers): wall seconds by device, GPU-epochs,
    evaluations, designs pruned and draws rejected."""
    runs = [v for k, v in study.user_attrs.items() if k.startswith(RUN_TIME)]
    by_device: dict[str, float] = {}
    for r in runs:
        by_device[r["device"]] = round(by_device.get(r["device"], 0.0) + r["wall_s"], 1)
    return {"runs": len(runs), "wall_s_by_device": by_device, "gpu_epochs": int(sum(summary.get("run_epochs", {}).values())),
            "evaluations": int(sum(summary["n_evaluations"].values())), "pruned": int(sum(summary.get("n_pruned", {}).values())),
            "rejected": int(sum(summary.get("n_rejected", {}).values()))}


def evaluate_design(cfg, out: Path) -> Outcome:
    """role=evaluate: design.xi alone, as a launcher job of the sweeper; its outcome also goes to out/outcome.json.
    A write the job's machine refused is an interrupted outcome (retried, as a cancelled job's), never the design's FAIL."""
    from hexdesign.sim.devices import device_name

    out = Path(out)
    try:
        o = make_objective(cfg, out).evaluate([cfg.design.validate_xi(cfg.design.xi)])[0]
    except Exception as e:
        if not machine_refused_write(e):
            raise
        why = refused_write(e)  # a write this job's machine refused (a full disk): not the design's failure, the study retries it
        log.warning("%s; the design is given back to the study, which evaluates it again", why)
        return Outcome(None, interrupted=True, error=f"{why} (on {socket.gethostname()})")
    device = cfg.sim.device
    if device.startswith("cuda"):
        device = f"{device} ({device_name(device)})"
    o.params = {**o.params, "device": device}
    write_json(out / "outcome.json", o.to_dict())
    return o
