"""The MLflow schema of an evaluated airframe: runs that filter and plot in the UI and in pandas."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

mlflow = pytest.importorskip("mlflow")  # the GPU image has no MLflow unless docs/device_mlflow.sh's bundle came along
from mlflow.exceptions import MlflowException  # noqa: E402
from mlflow.tracking import MlflowClient  # noqa: E402

from hexdesign import provenance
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
    assert json.loads(row["tags.hexdesign.software"]) == provenance.software()  # the package set that ran (and its id)
    assert row["tags.hexdesign.software_id"] == provenance.software_id(provenance.software())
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


_FIRST_USE = """
import sys, time
from pathlib import Path
from hexdesign.tracking.config import TrackingConfig
from hexdesign.tracking.mlflow_tracker import MlflowTracker
d = Path(sys.argv[1])
(d / f"ready-{sys.argv[2]}").touch()
while not (d / "go").exists():
    time.sleep(0.002)
t = MlflowTracker(TrackingConfig(tracking_uri=f"sqlite:///{d}/m.db", artifact_root=str(d / "art"), experiment="t"))
print("ok", t.experiment_id)
"""


def test_workers_opening_a_new_sqlite_store_at_one_instant_all_start(tmp_path):
    """MLflow creates and migrates a new SQLite file's schema on first use; 4 workers doing it at once crashed 3 or 4
    of 4 ('table ... already exists', a failed alembic migration). The first use holds a file lock beside the store."""
    import time

    n = 4
    procs = [subprocess.Popen([sys.executable, "-c", _FIRST_USE, str(tmp_path), str(i)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for i in range(n)]
    deadline = time.time() + 240
    while len(list(tmp_path.glob("ready-*"))) < n and time.time() < deadline:  # every import done: released together
        time.sleep(0.05)
    (tmp_path / "go").touch()
    outs = [p.communicate(timeout=240) for p in procs]
    assert all(p.returncode == 0 for p in procs), [err[-1500:] for _, err in outs]
    assert len({out.split()[1] for out, _ in outs}) == 1  # one experiment


@pytest.mark.parametrize("repeat", range(3))
def test_workers_writing_one_new_tag_of_the_parent_at_one_instant_all_succeed(tracking, repeat):
    """MLflow's set_tag reads, then inserts a new key: released together from a barrier, the workers that lose the
    insert retry as an update (study_state at every worker's start and end), none fails."""
    import threading
    from concurrent.futures import ThreadPoolExecutor

    n = 8
    t = MlflowTracker(tracking, f"race{repeat}", {}, lambda k, v: None)
    barrier = threading.Barrier(n, timeout=60)

    def write(i):
        barrier.wait()
        t._set_tag(t.parent, "raced", str(i))

    with ThreadPoolExecutor(n) as pool:
        list(pool.map(write, range(n)))
    assert MlflowClient(tracking.tracking_uri).get_run(t.parent).data.tags["raced"] in {str(i) for i in range(n)}


@pytest.mark.parametrize("repeat", range(3))
def test_workers_starting_a_new_study_at_one_instant_share_one_parent_run(tracking, tmp_path, monkeypatch, repeat):
    """Every worker creates its parent run at the same instant (a barrier inside the creation); the study's
    ledger keeps the first stored, the others delete theirs: one live parent, every worker's children under it."""
    import threading
    from concurrent.futures import ThreadPoolExecutor

    import sqlalchemy as sa

    from hexdesign.optimize.ledger import Ledger, Owner

    n = 4
    ledger = Ledger(sa.create_engine(f"sqlite:///{tmp_path}/study{repeat}.db"), "s5", Owner.me(), grace_s=30)
    barrier, create = threading.Barrier(n, timeout=60), MlflowTracker._create

    def create_together(self, name, tags, parent):
        run_id = create(self, name, tags, parent)
        if parent is None and "hexdesign.study" in tags:
            barrier.wait()  # all parents exist before any worker stores its own
        return run_id

    monkeypatch.setattr(MlflowTracker, "_create", create_together)
    attrs = {}
    with ThreadPoolExecutor(n) as pool:
        workers = list(pool.map(lambda _: MlflowTracker(tracking, "s5", {}, attrs.__setitem__, claim_once=ledger.once), range(n)))
    assert len({w.parent for w in workers}) == 1 and attrs["mlflow_parent_run_id"] == workers[0].parent
    client = MlflowClient(tracking.tracking_uri)
    exp = client.get_experiment_by_name(tracking.experiment).experiment_id
    live = client.search_runs([exp], "tags.`hexdesign.study` = 's5'")
    assert [r.info.run_id for r in live] == [workers[0].parent]  # the losers' parents are deleted, not listed


# ---------------------------------------------------------------- every evaluated airframe: evaluate, reference, compare
def _result(seeds=(0, 1), kept=1, value=4.5, policy=True):
    from hexdesign.evaluation.halving import EvaluationResult

    state = None
    if policy:
        from hexdesign.evaluation.halving import policy_state
        from hexdesign.rl.networks import ActorCritic

        state = policy_state(ActorCritic(1, 15, 6, [16, 16], seed=3), kept)
    curves = {str(s): [{"epoch": e, "stage": 0, "lr": 1e-3, "reward": 0.1 * e, "crossed": 1.0, "missed": 0.0, "crashes": 0.0}
                       for e in range(1, 6)] for s in seeds}
    return EvaluationResult(value, 2.0, 0.1, 0.0, True, [{"seed": s, "epochs": 5, "task_performance": [value + s], "kept": s == kept} for s in seeds],
                            env_steps=100, wall_time_s=3.0, curves=curves, policy=state)


def test_the_reference_design_is_a_child_of_the_study_with_its_policy(tracking, design_of, constants):
    from hexdesign.design.build import build_airframe
    from hexdesign.tracking.runs import log_reference

    attrs = {}
    t = MlflowTracker(tracking, "s4", attrs, attrs.__setitem__, context={"task": "task_b", "encoding": "hex15"})
    design = design_of("planar")
    rid = log_reference(t, design, build_airframe(design, constants), _result())
    c = MlflowClient(tracking.tracking_uri)
    run = c.get_run(rid)
    assert run.data.tags["mlflow.parentRunId"] == t.parent and run.data.params["stage"] == "reference"
    assert run.data.params["design"] == "planar" and run.data.params["task"] == "task_b" and "x00" not in run.data.params
    assert run.data.metrics["task_performance"] == 4.5 and "m6.alpha_deg" in run.data.params
    assert {a.path for a in c.list_artifacts(rid)} >= {"policy.pt"} and "policy.onnx" not in {a.path for a in c.list_artifacts(rid)}
    assert [m.step for m in c.get_metric_history(rid, "curve.reward")] == [1, 2, 3, 4, 5]  # the kept seed (1)


def test_a_comparison_is_a_parent_with_one_child_per_design_task_variant_and_repeat(tracking, design_of, constants, tmp_path):
    import pandas as pd

    from hexdesign.design.build import build_airframe
    from hexdesign.studies.compare import Trained
    from hexdesign.tracking.runs import log_comparison

    tracking.export_onnx = True
    enc = design_of("hex15", "design.xi=[0.2,0.5,0.5,0.55,0.5,0.2,0.5,0.5,0.45,0.5,0.2,0.5,0.5,0.5,0.5]")
    built = {"opt": build_airframe(enc, constants), "planar": build_airframe(design_of("planar"), constants)}
    trained = [Trained(d, v, "task_b", r, built[d].airframe, None, _result(policy=(d == "opt" or r == 0))) for d in built
               for v in ("default", "smooth") for r in range(2)]
    results = pd.DataFrame([{"design": t.design, "variant": t.variant, "train_task": "task_b", "eval_task": e, "field": f, "scale": 1.0,
                             "repeat": t.repeat, "task_performance": 10.0 * t.repeat + (e == "task_a")}
                            for t in trained for e in ("task_b", "task_a") for f in ("", "jump_probability")])
    (tmp_path / "cmp").mkdir()
    (tmp_path / "cmp" / "summary.md").write_text("# table")
    parent = log_comparison(tracking, "smoke", tmp_path / "cmp", trained, built, {"opt": list(enc.xi)}, results,
                            context={"evaluation": "smoke_compare"}, config_yaml="compare: {}\n")
    mlflow.set_tracking_uri(tracking.tracking_uri)
    runs = mlflow.search_runs(experiment_names=["t"], filter_string=f"tags.mlflow.parentRunId = '{parent}' and params.ppo = 'smooth'")
    assert len(runs) == 4 and set(runs["params.design"]) == {"opt", "planar"} and set(runs["params.repeat"]) == {"0", "1"}
    assert (runs["params.compare"] == "smoke").all() and (runs["params.stage"] == "compare").all()
    assert (runs["params.evaluation"] == "smoke_compare").all()
    opt = runs[runs["params.design"] == "opt"]
    assert opt["params.x03"].astype(float).tolist() == [0.55, 0.55] and runs[runs["params.design"] == "planar"]["params.x00"].isna().all()
    r1 = runs[(runs["params.design"] == "planar") & (runs["params.repeat"] == "1")].iloc[0]
    assert r1["metrics.on_task_a.task_performance"] == 11.0 and r1["metrics.on_task_b.task_performance"] == 10.0
    c = MlflowClient(tracking.tracking_uri)
    assert {a.path for a in c.list_artifacts(opt.run_id.iloc[0])} >= {"policy.pt", "policy.onnx", "config.yaml"}
    assert "policy.pt" not in {a.path for a in c.list_artifacts(r1.run_id)}  # it had no policy
    assert "summary.md" in {a.path for a in c.list_artifacts(parent)} and c.get_run(parent).data.tags["hexdesign.kind"] == "compare"


@pytest.mark.timeout(460)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_hexdesign_evaluate_is_one_tracked_run_with_its_policy_as_pt_and_onnx(tmp_path):
    """On rajappa, a baseline the collision repair leaves alone (franchi's repair search took 7-30 s of the run)."""
    import subprocess
    import sys

    import onnxruntime as ort
    import torch

    from hexdesign.sim2real.export import DeployedPolicy
    from tests.test_app_evaluate import TINY

    store = [f"tracking.tracking_uri=sqlite:///{tmp_path}/ml.db", f"tracking.artifact_root={tmp_path}/art", "tracking.experiment=ev"]
    cmd = [sys.executable, "-m", "hexdesign.apps.evaluate", "design=rajappa", *[o for o in TINY if o != "tracking=none"], *store]
    r = subprocess.run([*cmd, f"hydra.run.dir={tmp_path}/run", "tracking.export_onnx=true"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    mlflow.set_tracking_uri(f"sqlite:///{tmp_path}/ml.db")
    runs = mlflow.search_runs(experiment_names=["ev"], filter_string="params.design = 'rajappa' and params.stage = 'evaluate'")
    assert len(runs) == 1 and f"MLflow run {runs.run_id[0]}" in r.stdout
    row = runs.iloc[0]
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert row["params.task"] == "smoke" and row["params.ppo"] == "smoke"
    assert row["params.evaluation"] == s["evaluation"] and s["evaluation"].startswith("smoke (modified: epochs=[2, 2]")  # TINY's changes
    assert row["metrics.task_performance"] == pytest.approx(s["task_performance"]) and row["tags.hexdesign.status"] == "feasible"
    c = MlflowClient(f"sqlite:///{tmp_path}/ml.db")
    assert {a.path for a in c.list_artifacts(row.run_id)} >= {"policy.pt", "policy.onnx", "summary.json", "training_curves.png", "config.yaml",
                                                             "render.png", "envelope.png"}  # the airframe, as a study's trials have it
    assert len(c.get_metric_history(row.run_id, "curve.reward")) == 4  # the kept seed: 2 + 2 epochs, every one logged
    onnx = c.download_artifacts(row.run_id, "policy.onnx", str(tmp_path))
    obs = torch.randn(8, 15)
    want = DeployedPolicy(torch.load(tmp_path / "run" / "policy.pt", weights_only=True)).eval()(obs).detach().numpy()
    got = ort.InferenceSession(onnx, providers=["CPUExecutionProvider"]).run(None, {"obs": obs.numpy()})[0]
    assert np.abs(got - want).max() < 1e-5  # the artifact is the policy the run wrote
    # a store that cannot serve is refused before the training: one line, exit 2, nothing written
    (tmp_path / "bad.db").write_text("not a database")
    r = subprocess.run([*cmd, f"tracking.tracking_uri=sqlite:///{tmp_path}/bad.db", f"hydra.run.dir={tmp_path}/bad"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.strip().splitlines()[-1].startswith("error: tracking.tracking_uri:") and "Traceback" not in r.stderr
    assert not (tmp_path / "bad").exists()
