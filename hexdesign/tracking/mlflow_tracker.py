"""MLflow tracking of a study: one parent run per study, one child run per evaluated airframe.

Nothing on the hot path logs: the study calls the tracker before and after each evaluation.
Child runs still RUNNING from a worker that was killed are marked KILLED when the study resumes;
an evaluation that raised or returned NaN ends FAILED.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from mlflow.tracking import MlflowClient

from hexdesign.tracking.config import TrackingConfig


class MlflowTracker:
    def __init__(self, cfg: TrackingConfig, study_name: str, study_attrs: dict, set_study_attr):
        Path(cfg.artifact_root).mkdir(parents=True, exist_ok=True)
        self.client = MlflowClient(tracking_uri=cfg.tracking_uri)
        exp = self.client.get_experiment_by_name(cfg.experiment)
        self.experiment_id = exp.experiment_id if exp else self.client.create_experiment(
            cfg.experiment, artifact_location=Path(cfg.artifact_root).resolve().as_uri())
        parent = study_attrs.get("mlflow_parent_run_id")
        if parent is None:
            parent = self.client.create_run(self.experiment_id, run_name=study_name, tags={"hexdesign.study": study_name}).info.run_id
            set_study_attr("mlflow_parent_run_id", parent)
        else:
            self.client.update_run(parent, status="RUNNING")
        self.parent = parent
        self._mark_orphans_killed()
        self.steps = len(self.client.get_metric_history(parent, "best_so_far"))

    def _mark_orphans_killed(self) -> None:
        runs = self.client.search_runs([self.experiment_id], filter_string=f"tags.mlflow.parentRunId = '{self.parent}' and attributes.status = 'RUNNING'")
        for r in runs:
            pid = r.data.tags.get("hexdesign.pid")
            if pid is None or not _alive(int(pid), r.data.tags.get("hexdesign.host")):
                self.client.set_terminated(r.info.run_id, status="KILLED")

    def log_params(self, params: dict) -> None:
        for k, v in params.items():
            self.client.log_param(self.parent, k, str(v)[:6000])

    def start_evaluation(self, number: int, stage: str, xi) -> str:
        run = self.client.create_run(self.experiment_id, run_name=f"trial-{number:04d}", tags={
            "mlflow.parentRunId": self.parent, "hexdesign.stage": str(stage), "hexdesign.trial": str(number),
            "hexdesign.pid": str(os.getpid()), "hexdesign.host": os.uname().nodename})
        rid = run.info.run_id
        self.client.log_param(rid, "xi", json.dumps([round(float(v), 6) for v in xi]))
        self.client.log_param(rid, "stage", stage)
        return rid

    def end_evaluation(self, run_id: str, outcome, best_so_far) -> None:
        for k, v in outcome.params.items():
            self.client.log_param(run_id, k, str(v)[:6000])
        metrics = dict(outcome.metrics)
        if outcome.value is not None:
            metrics["task_performance"] = outcome.value
        for k, v in metrics.items():
            if isinstance(v, (int, float)):
                self.client.log_metric(run_id, k, float(v))
        self.client.set_tag(run_id, "hexdesign.feasible", str(outcome.feasible))
        for name, path in outcome.artifacts.items():
            if Path(path).exists():
                self.client.log_artifact(run_id, str(path))
        if outcome.error:
            self.client.set_tag(run_id, "hexdesign.error", outcome.error[:5000])
        self.client.set_terminated(run_id, status="FAILED" if outcome.value is None else "FINISHED")
        if best_so_far is not None:
            self.client.log_metric(self.parent, "best_so_far", float(best_so_far), step=self.steps)
            self.steps += 1

    def abandon_evaluation(self, run_id: str) -> None:
        """An evaluation cut off before it was judged (retried under another run): KILLED."""
        self.client.set_terminated(run_id, status="KILLED")

    def is_ended(self, run_id: str) -> bool:
        return self.client.get_run(run_id).info.status in ("FINISHED", "FAILED")

    def finish(self, status: str = "FINISHED", artifacts=()) -> None:
        for p in artifacts:
            if Path(p).exists():
                self.client.log_artifact(self.parent, str(p))
        self.client.set_terminated(self.parent, status=status)


def _alive(pid: int, host: str | None) -> bool:
    if host is not None and host != os.uname().nodename:
        return True  # another machine's worker: leave it to its own resume
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    return pid != os.getpid()
