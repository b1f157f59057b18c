"""A comparison in MLflow: one parent run holding every file of the comparison, one child run per training."""

from __future__ import annotations

from pathlib import Path

from hexdesign.tracking.config import TrackingConfig


def log_comparison(tracking: TrackingConfig, name: str, out: Path, trained) -> str:
    """Log the trainings (studies.compare.Trained) and the files under `out`; returns the parent run's id."""
    from mlflow.tracking import MlflowClient

    Path(tracking.artifact_root).mkdir(parents=True, exist_ok=True)
    c = MlflowClient(tracking.tracking_uri)
    exp = c.get_experiment_by_name(tracking.experiment)
    eid = exp.experiment_id if exp else c.create_experiment(tracking.experiment, artifact_location=Path(tracking.artifact_root).resolve().as_uri())
    parent = c.create_run(eid, run_name=f"compare-{name}", tags={"hexdesign.kind": "compare"}).info.run_id
    for t in trained:
        child = c.create_run(eid, run_name=f"{t.design}-{t.train_task}-{t.variant}-r{t.repeat}",
                             tags={"mlflow.parentRunId": parent, "hexdesign.design": t.design, "hexdesign.task": t.train_task,
                                   "hexdesign.variant": t.variant}).info.run_id
        c.log_metric(child, "task_performance", t.result.task_performance)
        c.set_terminated(child)
    c.log_artifacts(parent, str(out))
    c.set_terminated(parent)
    return parent
