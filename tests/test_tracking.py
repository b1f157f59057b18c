"""The MLflow schema of an evaluated airframe: runs that filter and plot in the UI and in pandas."""

from __future__ import annotations

import json
import math

import mlflow
import numpy as np
import pytest
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

from hexdesign.design.poses import MotorAngles, MotorLayout
from hexdesign.optimize.objective import Outcome
from hexdesign.tracking import schema
from hexdesign.tracking.config import TrackingConfig
from hexdesign.tracking.mlflow_tracker import MlflowTracker


@pytest.fixture
def tracking(tmp_path):
    return TrackingConfig(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db", artifact_root=str(tmp_path / "art"), experiment="t")


def _outcome(value=12.5, feasible=True, seeds=(3, 4), points=300, **kw):
    motors = [MotorAngles(0.2, 0.1 * k, 1.0 * k, 0.3, 0.5 + k) for k in range(6)]
    layout = MotorLayout.from_angles(motors)
    curves = {str(s): [{"epoch": e, "stage": int(e > points // 2), "lr": 3e-4, "reward": 0.01 * e + s, "crossed": 1.0, "missed": 0.0,
                        "crashes": 0.0, "gate_distance": 2.0} for e in range(1, points + 1)] for s in seeds}
    return Outcome(value, feasible, metrics={"gates_crossed_mean": 3.0, "wall_time_s": 10.0},
                   params={"motors": json.dumps(layout.to_json()), "kept_seed": seeds[0], "mass_kg": 0.5}, curves=curves, **kw), motors


def test_child_runs_carry_context_components_poses_status_curves_config_and_commit(tracking, tmp_path):
    attrs = {}
    t = MlflowTracker(tracking, "s1", attrs, attrs.__setitem__, context={"task": "task_b", "encoding": "hex15", "evaluation": "quick",
                                                                         "ppo": "default"}, config_yaml="task:\n  name: task_b\n")
    xi = np.linspace(0, 1, 15)
    out, motors = _outcome()
    rid = t.start_evaluation(7, "bo", xi)
    t.end_evaluation(rid, out, 12.5)
    failed = t.start_evaluation(8, "cmaes", xi)
    t.end_evaluation(failed, Outcome(None, error="RuntimeError: boom"), 12.5)
    t.finish()

    mlflow.set_tracking_uri(tracking.tracking_uri)
    runs = mlflow.search_runs(experiment_names=["t"], filter_string="params.task = 'task_b' and params.stage = 'bo'")
    assert len(runs) == 1  # a child run found by the study's task (the parent has no stage)
    row = runs.iloc[0]
    assert [float(row[f"params.x{i:02d}"]) for i in range(15)] == pytest.approx(xi, abs=1e-6)
    for k, m in enumerate(motors, 1):  # the poses, back in canonical ranges
        canon = MotorLayout.from_angles([m]).to_angles()[0]
        assert float(row[f"params.m{k}.gamma_deg"]) == pytest.approx(math.degrees(canon.gamma), abs=0.01)
        assert 0 <= float(row[f"params.m{k}.gamma_deg"]) < 360
    assert row["params.encoding"] == "hex15" and row["params.study"] == "s1" and row["params.trial"] == "7"
    assert row["tags.hexdesign.status"] == "feasible" and row["metrics.task_performance"] == 12.5
    assert len(row["tags.mlflow.source.git.commit"]) == 40  # the checkout this test runs from
    c = MlflowClient(tracking.tracking_uri)
    hist = c.get_metric_history(rid, "curve.reward")  # the kept seed's curve, stepped by epoch
    assert [m.step for m in hist] == list(range(1, 301)) and hist[-1].value == pytest.approx(3 + 3.0)
    assert len(c.get_metric_history(rid, "seed4.reward")) == 300 and c.get_metric_history(rid, "seed3.stage")[-1].value == 1
    assert c.download_artifacts(rid, "config.yaml", str(tmp_path)).endswith("config.yaml")
    bad = c.get_run(failed)
    assert bad.info.status == "FAILED" and bad.data.tags["hexdesign.status"] == "failed" and "boom" in bad.data.tags["hexdesign.error"]


@pytest.mark.parametrize("kw,status", [({"feasible": False, "value": 0.0}, "infeasible"), ({"interrupted": True, "value": None}, "interrupted")])
def test_status_tags(kw, status):
    out, _ = _outcome(**{"value": kw.pop("value")}, **kw)
    assert schema.status_of(out) == status


def test_a_single_evaluation_is_a_run_of_the_same_schema_without_a_parent(tracking):
    t = MlflowTracker(tracking, context={"task": "smoke", "design": "planar"})
    out, _ = _outcome(seeds=(0,), points=5)
    rid = t.log_evaluation("evaluate planar", None, out, stage="evaluate")
    run = MlflowClient(tracking.tracking_uri).get_run(rid)
    assert "mlflow.parentRunId" not in run.data.tags and run.data.params["design"] == "planar" and "trial" not in run.data.params
    assert run.data.params["m1.r_m"] == "0.2" and run.data.metrics["task_performance"] == 12.5 and run.info.status == "FINISHED"


def test_curves_go_out_in_few_requests(tracking, monkeypatch):
    """8 seeds x 600 points x 6 fields + the kept seed's 3 again + 3 scalars: in batches of 1,000, not one request each."""
    t = MlflowTracker(tracking, "s2", {}, lambda k, v: None)
    calls = []
    real = t.client.log_batch
    monkeypatch.setattr(t.client, "log_batch", lambda *a, **k: (calls.append(len(k.get("metrics", []))), real(*a, **k))[1])
    out, _ = _outcome(seeds=tuple(range(8)), points=600)
    rid = t.start_evaluation(0, "bo", [0.5] * 15)
    t.end_evaluation(rid, out, 1.0)
    n = sum(calls)
    assert n == 8 * 600 * 6 + 600 * 3 + 3 and len(calls) <= math.ceil(n / 1000) + 2


def test_workers_logging_the_study_parameters_at_once_all_succeed(tracking):
    """Every worker of a study logs the parent's parameters; a lost race to log the same value is no error."""
    from concurrent.futures import ThreadPoolExecutor

    attrs = {}
    first = MlflowTracker(tracking, "s3", attrs, attrs.__setitem__)
    workers = [MlflowTracker(tracking, "s3", attrs, attrs.__setitem__) for _ in range(6)]
    with ThreadPoolExecutor(6) as pool:
        list(pool.map(lambda t: t.log_params({"stages": "- sobol\n- gp\n", "n": 3}), workers))
    first.log_params({"stages": "- sobol\n- gp\n"})  # again: nothing to do
    assert MlflowClient(tracking.tracking_uri).get_run(first.parent).data.params == {"stages": "- sobol\n- gp\n", "n": "3", "study": "s3"}
    with pytest.raises(MlflowException):
        first.log_params({"n": 4})  # another value for a kept parameter is still an error
