"""Evaluated airframes outside a study's loop, tracked with the study's schema (`schema.py`): a
`hexdesign-evaluate` run, a study's reference design, and a comparison (a parent run with one child per
design x task x PPO variant x repeat). The apps call these after they wrote their own files."""

from __future__ import annotations

import tempfile
from pathlib import Path

from hexdesign.tracking.config import TrackingConfig
from hexdesign.tracking.schema import evaluation_outcome


def prepare_store(cfg: TrackingConfig, field: str = "tracking.tracking_uri") -> None:
    """Before any work: refuse a store that cannot serve (a damaged SQLite file, a silent server), and make the
    folder of a local SQLite store."""
    import importlib.util

    from hexdesign.errors import ConfigError
    from hexdesign.optimize.storage import check_storage

    if importlib.util.find_spec("mlflow") is None:
        raise ConfigError(field.rsplit(".", 1)[0], "MLflow is not installed here (pip install mlflow-skinny), or run with tracking=none")
    check_storage(cfg.tracking_uri, field, database_only=True)
    if cfg.tracking_uri.startswith("sqlite:///"):
        Path(cfg.tracking_uri.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)


def training_context(cfg) -> dict:
    """What a run's training was: task, evaluation protocol and PPO preset (the Hydra choice, `default` without)."""
    from hydra.core.hydra_config import HydraConfig

    choices = HydraConfig.get().runtime.choices if HydraConfig.initialized() else {}
    return {"task": cfg.task.name, "evaluation": cfg.evaluation.name, "ppo": choices.get("ppo") or "default"}


def _xi(design) -> list | None:
    """The design vector of an encoding (None for a fixed baseline design)."""
    xi = getattr(design, "xi", None)
    return list(xi) if xi is not None else None


def _with_policy(result, artifacts: dict, folder: Path) -> dict:
    """The artifacts, with the kept policy written as policy.pt into `folder` when it is not among them yet."""
    if result.policy is None or "policy" in artifacts:
        return artifacts
    import torch  # here: a study on the analytic objective tracks without loading torch

    torch.save(result.policy, folder / "policy.pt")
    return {**artifacts, "policy": folder / "policy.pt"}


def run_key(out: Path, cfg) -> str:
    """What one MLflow run records (its RUN_KEY tag): the run folder and the settings (a dataclass config) but how the
    run executes (device, cpu_threads: as the evaluation checkpoint's fingerprint) and where it is tracked. The same
    command in the same folder (a resume, or a finished evaluation run again) has the same key, and so continues
    the run it started; another folder is another evaluation, with a run of its own."""
    import dataclasses
    import hashlib

    from hexdesign.evaluation.checkpoint import fingerprint

    settings = fingerprint(dataclasses.replace(cfg, tracking=None) if hasattr(cfg, "tracking") else cfg)
    return hashlib.sha256(f"{Path(out).resolve()}\n{settings}".encode()).hexdigest()[:32]


def log_single_evaluation(cfg: TrackingConfig, name: str, design, built, result, *, context: dict, artifacts: dict,
                          config_yaml: str | None = None, stage: str = "evaluate", key: str | None = None,
                          before_logging=None) -> str:
    """One run, no parent: `hexdesign-evaluate`'s airframe, its policy, curves and files. `key` (run_key): the run
    of an earlier attempt at this evaluation is continued, or left as it is when it FINISHED with this result;
    `before_logging(run_id)` is called before anything is logged to it (the app records the id in summary.json)."""
    from hexdesign.tracking.mlflow_tracker import MlflowTracker

    tracker = MlflowTracker(cfg, context=context, config_yaml=config_yaml)
    with tempfile.TemporaryDirectory() as d:
        outcome = evaluation_outcome(result, built, _with_policy(result, artifacts, Path(d)))
        return tracker.log_evaluation(name, _xi(design), outcome, stage=stage, params={"design": design.name}, key=key,
                                      before_logging=before_logging)


def log_reference(tracker, design, built, result) -> str:
    """A study's reference design as a child of the study's parent run (stage `reference`)."""
    with tempfile.TemporaryDirectory() as d:
        outcome = evaluation_outcome(result, built, _with_policy(result, {}, Path(d)))
        return tracker.log_evaluation(f"reference-{design.name}", _xi(design), outcome, stage="reference",
                                      params={"design": design.name})


def log_comparison(cfg: TrackingConfig, name: str, out: Path, trained: list, built: dict, xis: dict, results=None,
                   context: dict | None = None, config_yaml: str | None = None, key: str | None = None) -> str:
    """A parent run `compare-<name>` holding the comparison's files, and a child per training (`Trained`):
    its design, task, PPO variant and repeat as parameters, its policy, curves, and its task performance on
    every evaluation task of `results` (`on_<task>.task_performance`, the nominal rows). `xis`: the design
    vector of each design that has one (the optimized design's). `key` (run_key): the parent run of an earlier
    attempt at this comparison and its children are continued (a child that FINISHED with its result is left as it
    is); when the parent FINISHED and every child has its result, nothing is logged."""
    from hexdesign.tracking.mlflow_tracker import MlflowTracker

    tracker = MlflowTracker(cfg, context={"compare": name, **(context or {})}, config_yaml=config_yaml)
    found = tracker.keyed_run(key) if key else None
    children = tracker.children(found.info.run_id) if found is not None else {}
    nominal = results[results["field"] == ""] if results is not None and len(results) else None
    with tempfile.TemporaryDirectory() as d:
        logged = []
        for t in trained:
            extra = {}
            if nominal is not None:
                mine = nominal[(nominal["design"] == t.design) & (nominal["variant"] == t.variant)
                               & (nominal["train_task"] == t.train_task) & (nominal["repeat"] == t.repeat)]
                extra = {f"on_{r.eval_task}.task_performance": float(r.task_performance) for r in mine.itertuples()}
            folder = Path(d) / str(len(logged))
            folder.mkdir()
            outcome = evaluation_outcome(t.result, built[t.design], _with_policy(t.result, {}, folder))
            outcome.metrics.update(extra)
            child = f"{t.design}-{t.train_task}-{t.variant}-r{t.repeat}"
            logged.append((t, child, outcome, f"{key}/{child}" if key else None))
        if found is not None and found.info.status == "FINISHED" and all(
                tracker.has_result(children.get(k), o) for _, _, o, k in logged):
            return found.info.run_id  # this comparison, finished and logged before: nothing new
        parent = tracker.open_parent(f"compare-{name}", {"hexdesign.kind": "compare"}, key=key)
        for t, child, outcome, child_key in logged:
            tracker.log_evaluation(child, xis.get(t.design), outcome, stage="compare", key=child_key, found=children.get(child_key),
                                   params={"design": t.design, "task": t.train_task, "ppo": t.variant, "repeat": t.repeat})
    tracker.client.log_artifacts(parent, str(out))
    tracker.client.set_terminated(parent)
    return parent
