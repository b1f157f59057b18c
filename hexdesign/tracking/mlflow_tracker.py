"""MLflow tracking: one parent run per study, one child run per evaluated airframe; single evaluations
(`hexdesign-evaluate`, a study's reference design) are runs of the same schema (`schema.py`).

Nothing on the hot path logs: the study calls the tracker before and after each evaluation, and each
call sends its parameters, metrics (the per-epoch curves included) and tags in a few `log_batch`
requests. Child runs still RUNNING from a worker that was killed are marked KILLED when the study
resumes; an evaluation that raised or returned NaN ends FAILED.
"""

from __future__ import annotations

import os
import time
from contextlib import nullcontext
from pathlib import Path

from mlflow.entities import Metric, Param, RunTag
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

from hexdesign.tracking import schema
from hexdesign.tracking.config import TrackingConfig

# the MLflow UI opens an experiment of this kind on its training runs (not on the GenAI overview)
EXPERIMENT_KIND, TRAINING = "mlflow.experimentKind", "custom_model_development"
# MLflow's limits per log_batch request
_MAX_METRICS, _MAX_PARAMS, _MAX_TAGS = 1000, 100, 100
# the tag naming what one run records (an evaluation's or a comparison's run folder and settings): a rerun of it (a
# resume, a finished one run again) finds its run and continues it, never a second run (hexdesign.tracking.runs.run_key)
RUN_KEY = "hexdesign.run_key"
RUN_TIME_METRICS = ("wall_time_s",)  # differ between two finishes of one evaluation (a resume adds the time before it)
LOOK_UP = object()  # log_evaluation's `found` when the caller did not look the keyed run up


class MlflowTracker:
    def __init__(self, cfg: TrackingConfig, study_name: str | None = None, study_attrs: dict | None = None, set_study_attr=None,
                 context: dict | None = None, config_yaml: str | None = None, claim_once=None):
        """`context`: parameters every run carries (task, encoding, evaluation, ppo, ...); `config_yaml`:
        the resolved configuration, kept as `config.yaml` on every run. Without a study, runs have no parent.
        `claim_once(key, make)`: the study's write-once store (the ledger's `once`), so that workers starting a
        new study at the same instant agree on one parent run (a loser deletes the run it made)."""
        Path(cfg.artifact_root).mkdir(parents=True, exist_ok=True)
        with _first_use_lock(cfg.tracking_uri):
            self.client = MlflowClient(tracking_uri=cfg.tracking_uri)
            exp = self._experiment(cfg)
        if exp and EXPERIMENT_KIND not in exp.tags:  # made by an older version, or by hand
            self.client.set_experiment_tag(self.experiment_id, EXPERIMENT_KIND, TRAINING)
        self.context = {k: str(v) for k, v in (context or {}).items()}
        if study_name is not None:
            self.context.setdefault("study", study_name)
        self.config_yaml = config_yaml
        self.export_onnx = cfg.export_onnx
        self.tracking_s = 0.0  # seconds spent in MLflow calls (the overhead, reported by the study)
        self.parent, self.steps = None, 0
        if study_name is None:
            return
        parent = (study_attrs or {}).get("mlflow_parent_run_id")
        if parent is None:
            made = []

            def make() -> str:
                made.append(self._create(study_name, {"hexdesign.study": study_name}, parent=None))
                return made[-1]

            parent = claim_once("mlflow_parent_run_id", make) if claim_once else make()
            for run_id in made:
                if run_id != parent:  # another worker's parent run was stored first
                    self.client.delete_run(run_id)
            set_study_attr("mlflow_parent_run_id", parent)  # the same value from every worker
        else:
            self.client.update_run(parent, status="RUNNING")
        self._set_tag(parent, "study_state", "running")  # until a worker ends it (finish)
        self.parent = parent
        self._mark_orphans_killed()
        self.steps = len(self.client.get_metric_history(parent, "best_so_far"))

    # ------------------------------------------------------------------ plumbing
    def _experiment(self, cfg: TrackingConfig):
        """The experiment, made when missing (by one worker: another that made it first is read back)."""
        exp = self.client.get_experiment_by_name(cfg.experiment)
        if exp is None:
            try:
                self.client.create_experiment(cfg.experiment, artifact_location=Path(cfg.artifact_root).resolve().as_uri(),
                                              tags={EXPERIMENT_KIND: TRAINING})
            except MlflowException:
                pass  # made by another worker meanwhile (PostgreSQL; SQLite's first use is serialised): read it below
            exp = self.client.get_experiment_by_name(cfg.experiment)
        self.experiment_id = exp.experiment_id
        return exp

    def _create(self, name: str, tags: dict, parent: str | None) -> str:
        tags = {**schema.source_tags(), **tags, **({"mlflow.parentRunId": parent} if parent else {})}
        rid = self.client.create_run(self.experiment_id, run_name=name, tags=tags).info.run_id
        self._batch(rid, params=self.context)
        if self.config_yaml:
            self.client.log_text(rid, self.config_yaml, "config.yaml")
        return rid

    def _set_tag(self, run_id: str, key: str, value: str) -> None:
        """MLflow's set_tag on a SQL store reads, then inserts a new key: two workers writing one parent's new tag at
        once make the second insert fail. That one retries, and then updates the row the first wrote."""
        for attempt in range(3):
            try:
                self.client.set_tag(run_id, key, value)
                return
            except MlflowException as e:
                raced = "UNIQUE" in str(e).upper() or "DUPLICATE" in str(e).upper()  # SQLite's and PostgreSQL's words
                if attempt == 2 or not raced:
                    raise

    def _batch(self, run_id: str, params: dict | None = None, metrics: list | None = None, tags: dict | None = None) -> None:
        """Everything in as few requests as MLflow's per-request limits allow. A metric is (key, value, step) at this
        instant, or (key, value, step, timestamp_ms): logged again with the same four, MLflow keeps it once."""
        now = int(time.time() * 1000)
        ps = [Param(k, str(v)[:schema.PARAM_LIMIT]) for k, v in (params or {}).items()]
        ms = [Metric(m[0], m[1], m[3] if len(m) > 3 else now, m[2]) for m in (metrics or [])]
        ts = [RunTag(k, str(v)[:5000]) for k, v in (tags or {}).items()]
        while ps or ms or ts:
            self.client.log_batch(run_id, metrics=ms[:_MAX_METRICS], params=ps[:_MAX_PARAMS], tags=ts[:_MAX_TAGS])
            ps, ms, ts = ps[_MAX_PARAMS:], ms[_MAX_METRICS:], ts[_MAX_TAGS:]

    def open_parent(self, name: str, tags: dict | None = None, key: str | None = None) -> str:
        """A parent run outside an optuna study (a comparison): the runs started after it nest under it. With `key`,
        the run of that key when the store has it (set RUNNING again: a rerun continues it), else a new one."""
        t0 = time.perf_counter()
        found = self.keyed_run(key) if key else None
        if found is None:
            self.parent = self._create(name, {**(tags or {}), **({RUN_KEY: key} if key else {})}, parent=None)
        else:
            self.parent = found.info.run_id
            self.client.update_run(self.parent, status="RUNNING")
        self.tracking_s += time.perf_counter() - t0
        return self.parent

    def keyed_run(self, key: str):
        """The run tagged `key` (RUN_KEY) in this experiment, not deleted; the first made when there are several."""
        runs = self.client.search_runs([self.experiment_id], filter_string=f"tags.`{RUN_KEY}` = '{key}'", order_by=["attributes.start_time ASC"])
        return runs[0] if runs else None

    def children(self, parent: str) -> dict:
        """The runs under `parent` by their RUN_KEY (those without one left out)."""
        runs = self.client.search_runs([self.experiment_id], filter_string=f"tags.mlflow.parentRunId = '{parent}'", max_results=50000)
        return {r.data.tags[RUN_KEY]: r for r in runs if RUN_KEY in r.data.tags}

    @staticmethod
    def has_result(run, outcome) -> bool:
        """`run` FINISHED, with `outcome`'s status and every scalar metric (run times aside: RUN_TIME_METRICS)."""
        if run is None or run.info.status != "FINISHED" or run.data.tags.get("hexdesign.status") != schema.status_of(outcome):
            return False
        have = run.data.metrics
        return all(have.get(k) == v for k, v in schema.scalar_metrics(outcome).items() if k not in RUN_TIME_METRICS)

    def _log_artifacts(self, run_id: str, artifacts: dict) -> None:
        """The outcome's files; the policy (`policy.pt`) also as ONNX when `tracking.export_onnx` asks for it."""
        for name, path in artifacts.items():
            if not Path(path).exists():
                continue
            self.client.log_artifact(run_id, str(path))
            if name == "policy" and self.export_onnx:
                import tempfile

                from hexdesign.sim2real.export import DeployedPolicy, export_onnx, load_policy_state

                with tempfile.TemporaryDirectory() as d:
                    policy = DeployedPolicy(load_policy_state(str(path))).eval()
                    self.client.log_artifact(run_id, str(export_onnx(policy, Path(d) / "policy.onnx")))

    def _mark_orphans_killed(self) -> None:
        running = f"tags.mlflow.parentRunId = '{self.parent}' and attributes.status = 'RUNNING'"
        runs = self.client.search_runs([self.experiment_id], filter_string=running)
        for r in runs:
            pid = r.data.tags.get("hexdesign.pid")
            if pid is None or not _alive(int(pid), r.data.tags.get("hexdesign.host")):
                self.client.set_terminated(r.info.run_id, status="KILLED")

    # ------------------------------------------------------------------ the study's calls
    def log_params(self, params: dict) -> None:
        """Parameters of the study's parent run. Every worker of a study logs them: MLflow keeps a parameter
        once, so those already there are skipped, and a worker that loses a race to log the same value
        (an integrity error of the store) is fine; a different value is an error."""
        t0 = time.perf_counter()
        todo = {k: str(v)[:schema.PARAM_LIMIT] for k, v in params.items()}
        have = self.client.get_run(self.parent).data.params
        todo = {k: v for k, v in todo.items() if have.get(k) != v}
        try:
            self._batch(self.parent, params=todo)
        except MlflowException:
            have = self.client.get_run(self.parent).data.params
            if any(have.get(k) != v for k, v in todo.items()):
                raise
        self.tracking_s += time.perf_counter() - t0

    def start_evaluation(self, number: int, stage: str, xi, name: str | None = None, tags: dict | None = None) -> str:
        t0 = time.perf_counter()
        trial = {"trial": number} if number >= 0 else {}  # < 0: not a trial of a study
        rid = self._create(name or f"trial-{number:04d}", {**self._running_tags(stage, trial), **(tags or {})}, parent=self.parent)
        self._batch(rid, params={"stage": stage, **trial, **schema.design_params(xi)})
        self.tracking_s += time.perf_counter() - t0
        return rid

    @staticmethod
    def _running_tags(stage: str, trial: dict) -> dict:
        return {"hexdesign.stage": str(stage), "hexdesign.status": "running", "hexdesign.pid": str(os.getpid()),
                "hexdesign.host": os.uname().nodename, **{f"hexdesign.{k}": str(v) for k, v in trial.items()}}

    def _continue_evaluation(self, run, stage: str, xi) -> str:
        """A keyed run found again (its evaluation resumed, or finished again): RUNNING, with what start_evaluation
        gives a run logged again (the same values: MLflow keeps each once)."""
        rid = run.info.run_id
        self.client.update_run(rid, status="RUNNING")
        self._batch(rid, params={**self.context, "stage": stage, **schema.design_params(xi)}, tags=self._running_tags(stage, {}))
        if self.config_yaml:
            self.client.log_text(rid, self.config_yaml, "config.yaml")
        return rid

    def end_evaluation(self, run_id: str, outcome, best_so_far, curves_at_ms: int | None = None) -> None:
        """The outcome's metrics, curves, parameters, tags and files, and the run's end. `curves_at_ms`: the curves'
        timestamp (else now): the run's start, so that a run finished again keeps each curve point once."""
        t0 = time.perf_counter()
        metrics = [(k, v, 0) for k, v in schema.scalar_metrics(outcome).items()]
        curves = getattr(outcome, "curves", None) or {}
        metrics += [(*m, curves_at_ms) if curves_at_ms is not None else m for m in schema.curve_metrics(curves, outcome.params.get("kept_seed"))]
        tags = {"hexdesign.status": schema.status_of(outcome), "hexdesign.feasible": str(outcome.feasible)}
        if outcome.error:
            tags["hexdesign.error"] = outcome.error
        self._batch(run_id, params=schema.outcome_params(outcome), metrics=metrics, tags=tags)
        self._log_artifacts(run_id, outcome.artifacts)
        self.client.set_terminated(run_id, status="FAILED" if outcome.value is None else "FINISHED")
        if best_so_far is not None and self.parent:
            self.client.log_metric(self.parent, "best_so_far", float(best_so_far), step=self.steps)
            self.steps += 1
        self.tracking_s += time.perf_counter() - t0

    def log_evaluation(self, name: str, xi, outcome, stage: str = "single", tags: dict | None = None,
                       params: dict | None = None, key: str | None = None, found=LOOK_UP, before_logging=None) -> str:
        """One evaluated airframe outside the study's loop (the reference design, `hexdesign-evaluate`, a
        comparison's training); `params`: what this run has besides the tracker's context (its design, repeat).
        `key` (RUN_KEY): one run per key: the store's run of that key (`found`, when the caller looked it up; else
        looked up here) is continued, or left as it is when it FINISHED with this outcome (`has_result`); a new run only
        when there is none. `before_logging(run_id)`: called once the run is known, before anything is logged to it."""
        xi = xi if xi is not None else []
        if found is LOOK_UP:
            found = self.keyed_run(key) if key is not None else None
        if found is not None and self.has_result(found, outcome):
            if before_logging:
                before_logging(found.info.run_id)
            return found.info.run_id
        t0 = time.perf_counter()
        if found is not None:
            rid = self._continue_evaluation(found, stage, xi)
        else:
            rid = self.start_evaluation(-1, stage, xi, name=name, tags={RUN_KEY: key} if key else None)
        self.tracking_s += time.perf_counter() - t0
        if before_logging:
            before_logging(rid)
        if tags or params:
            t0 = time.perf_counter()
            self._batch(rid, params=params, tags=tags)
            self.tracking_s += time.perf_counter() - t0
        self.end_evaluation(rid, outcome, None, curves_at_ms=self.client.get_run(rid).info.start_time if key else None)
        return rid

    def abandon_evaluation(self, run_id: str) -> None:
        """An evaluation cut off before it was judged (retried under another run): KILLED."""
        self.client.set_terminated(run_id, status="KILLED")

    def is_ended(self, run_id: str) -> bool:
        return self.client.get_run(run_id).info.status in ("FINISHED", "FAILED")

    def finish(self, status: str = "FINISHED", artifacts=(), study_state: str | None = None) -> None:
        """End this worker's part of the parent run: its artifacts, the tag `study_state` (finished, paused: the same
        command resumes, killed, failed) and MLflow's status (a resumed study sets the run RUNNING again)."""
        if self.parent is None:
            return
        for p in artifacts:
            if Path(p).exists():
                self.client.log_artifact(self.parent, str(p))
        if study_state:
            self._set_tag(self.parent, "study_state", study_state)
        self.client.set_terminated(self.parent, status=status)


def _first_use_lock(tracking_uri: str):
    """A file lock beside a SQLite store for a worker's first calls: MLflow creates and migrates the schema of a new
    SQLite file on first use, and workers doing that at one instant corrupt each other's migration ('table ... already
    exists'). Other stores need none (a server, or PostgreSQL, initialised once by whoever created it)."""
    if not tracking_uri.startswith("sqlite:///"):
        return nullcontext()
    from filelock import FileLock

    db = Path(tracking_uri.removeprefix("sqlite:///"))
    db.parent.mkdir(parents=True, exist_ok=True)
    return FileLock(f"{db}.lock", timeout=600)


def _alive(pid: int, host: str | None) -> bool:
    if host is not None and host != os.uname().nodename:
        return True  # another machine's worker: leave it to its own resume
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    return pid != os.getpid()
