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


# ---------------------------------------------------------------- one MLflow run per evaluation and comparison, however often run
class Killed(BaseException):
    """Stands for SIGKILL: not an Exception, so nothing on the way out catches it."""


def _runs(uri: str, experiment: str, where: str = ""):
    mlflow.set_tracking_uri(uri)
    return mlflow.search_runs(experiment_names=[experiment], filter_string=where)


def _one_evaluation_run(uri: str, folder, points: int) -> None:
    """The store holds one run of the evaluation in `folder`: FINISHED, with its summary's result, each curve point once."""
    s = json.loads((folder / "summary.json").read_text())
    runs = _runs(uri, "ev", f"tags.`hexdesign.run_key` = '{_key(folder)}'")
    assert len(runs) == 1 and runs.run_id[0] == s["mlflow_run_id"], runs[["run_id", "status"]]
    row = runs.iloc[0]
    assert row.status == "FINISHED" and row["metrics.task_performance"] == s["task_performance"]
    assert row["metrics.gates_crossed_mean"] == s["gates_crossed_mean"] and row["tags.hexdesign.status"] == "feasible"
    c = MlflowClient(uri)
    assert [m.step for m in c.get_metric_history(row.run_id, "curve.reward")] == list(range(1, points + 1))
    assert "summary.json" in {a.path for a in c.list_artifacts(row.run_id)}


def _key(folder) -> str:
    from hexdesign.checked_config import app_config
    from hexdesign.tracking.runs import run_key

    return run_key(folder, app_config("evaluate", _EVALUATE_ARGS[folder]))


_EVALUATE_ARGS: dict = {}  # folder -> the overrides it was evaluated with (for its run key)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("killed_in", ["making the run", "recording it in summary.json", "logging its metrics", "logging its files"])
def test_an_evaluation_killed_while_it_logs_continues_its_mlflow_run(tmp_path, monkeypatch, killed_in):
    """Killed between two of its MLflow calls (the run made, its id not yet in summary.json; its metrics logged, its files
    not), the same evaluation run again continues the run it started: one run, FINISHED, each curve point once."""
    from hexdesign.evaluation import single
    from hexdesign.tracking.mlflow_tracker import MlflowTracker
    from tests.test_app_evaluate import TINY, evaluate_in

    uri = f"sqlite:///{tmp_path}/ml.db"
    args = ["design=planar", *[o for o in TINY if o != "tracking=none"], f"tracking.tracking_uri={uri}",
            f"tracking.artifact_root={tmp_path}/art", "tracking.experiment=ev"]
    out = tmp_path / "run"
    _EVALUATE_ARGS[out] = args

    def kill(*a, **k):
        raise Killed

    if killed_in == "making the run":
        create = MlflowTracker._create
        monkeypatch.setattr(MlflowTracker, "_create", lambda self, *a, **k: (create(self, *a, **k), kill())[0])
    elif killed_in == "recording it in summary.json":
        writes = []
        write_json = single.write_json
        monkeypatch.setattr(single, "write_json", lambda *a: kill() if len(writes) else (writes.append(1), write_json(*a))[1])
    elif killed_in == "logging its metrics":
        batch = MlflowTracker._batch
        monkeypatch.setattr(MlflowTracker, "_batch",
                            lambda self, rid, **k: (batch(self, rid, **k), kill())[0] if k.get("metrics") else batch(self, rid, **k))
    else:
        monkeypatch.setattr(MlflowTracker, "_log_artifacts", kill)
    with pytest.raises(Killed):
        evaluate_in(out, *args)
    monkeypatch.undo()
    runs = _runs(uri, "ev")
    assert len(runs) == 1 and runs.status[0] == "RUNNING"  # what the kill left
    evaluate_in(out, *args)
    assert len(_runs(uri, "ev")) == 1
    _one_evaluation_run(uri, out, points=4)
    evaluate_in(out, *args)  # finished and logged: run again, nothing new
    assert len(_runs(uri, "ev")) == 1
    _one_evaluation_run(uri, out, points=4)


@pytest.mark.timeout(1000)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_hexdesign_evaluate_run_again_or_killed_and_run_again_has_one_mlflow_run(tmp_path):
    """A finished evaluation run again (`resuming ...: only the final measurement left`) logged a second, identical run;
    one SIGKILLed at a random instant and run again: one run too. Another folder is another evaluation: a run of its own."""
    import random
    import signal
    import time

    from tests.test_app_evaluate import TINY

    uri = f"sqlite:///{tmp_path}/ml.db"
    args = ["design=planar", *[o for o in TINY if o != "tracking=none"], f"tracking.tracking_uri={uri}",
            f"tracking.artifact_root={tmp_path}/art", "tracking.experiment=ev"]
    cmd = lambda out: [sys.executable, "-m", "hexdesign.apps.evaluate", *args, f"hydra.run.dir={out}"]
    first = [subprocess.run(cmd(tmp_path / "run"), capture_output=True, text=True, timeout=300) for _ in range(2)]
    assert all(r.returncode == 0 for r in first), first[-1].stderr[-2000:]
    assert "only the final measurement left" in (tmp_path / "run" / "evaluate.log").read_text()
    assert len(_runs(uri, "ev")) == 1
    _EVALUATE_ARGS[tmp_path / "run"] = args
    _one_evaluation_run(uri, tmp_path / "run", points=4)
    rid = json.loads((tmp_path / "run" / "summary.json").read_text())["mlflow_run_id"]
    assert all(f"MLflow run {rid}" in r.stdout for r in first)
    ended = MlflowClient(uri).get_run(rid).info.end_time
    killed = tmp_path / "killed"
    p = subprocess.Popen(cmd(killed), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not (killed / ".hydra" / "overrides.yaml").exists() and p.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    try:
        p.wait(timeout=random.Random().uniform(0.0, 8.0))  # from the app's start to past its end (about 6 s on 2 cores)
    except subprocess.TimeoutExpired:
        p.send_signal(signal.SIGKILL)
        p.wait()
    again = subprocess.run(cmd(killed), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    _EVALUATE_ARGS[killed] = args
    _one_evaluation_run(uri, killed, points=4)
    assert len(_runs(uri, "ev")) == 2 and MlflowClient(uri).get_run(rid).info.end_time == ended  # the first one untouched


def test_a_comparison_killed_while_it_logs_continues_its_runs_and_run_again_logs_nothing(tracking, design_of, constants, tmp_path, monkeypatch):
    """log_comparison with a key (hexdesign-compare's run folder and settings): killed after its second child, then run
    again: one parent, each child once (the first two continued), each curve point once; run again once finished:
    nothing new (no run's end time moves)."""
    from hexdesign.design.build import build_airframe
    from hexdesign.studies.compare import Trained
    from hexdesign.tracking.mlflow_tracker import MlflowTracker
    from hexdesign.tracking.runs import log_comparison

    built = {"planar": build_airframe(design_of("planar"), constants)}
    trained = [Trained("planar", v, "task_b", r, built["planar"].airframe, None, _result(value=4.5 + r)) for v in ("default", "smooth")
               for r in range(2)]
    (tmp_path / "cmp").mkdir()
    (tmp_path / "cmp" / "summary.md").write_text("# table")
    log = lambda: log_comparison(tracking, "smoke", tmp_path / "cmp", trained, built, {}, key="k1")
    ends = []
    end = MlflowTracker.end_evaluation
    monkeypatch.setattr(MlflowTracker, "end_evaluation", lambda self, *a, **k: (end(self, *a, **k), ends.append(1),
                                                                                 len(ends) == 2 and (_ for _ in ()).throw(Killed()))[0])
    with pytest.raises(Killed):
        log()
    monkeypatch.undo()
    parent = log()
    assert len(_runs(tracking.tracking_uri, "t")) == 1 + 4
    children = _runs(tracking.tracking_uri, "t", f"tags.mlflow.parentRunId = '{parent}'")
    assert len(_runs(tracking.tracking_uri, "t", "tags.`hexdesign.kind` = 'compare'")) == 1 and len(children) == 4
    assert sorted(children["tags.mlflow.runName"]) == ["planar-task_b-default-r0", "planar-task_b-default-r1", "planar-task_b-smooth-r0",
                                                       "planar-task_b-smooth-r1"]
    assert (children.status == "FINISHED").all() and sorted(children["metrics.task_performance"]) == [4.5, 4.5, 5.5, 5.5]
    c = MlflowClient(tracking.tracking_uri)
    assert all([m.step for m in c.get_metric_history(rid, "curve.reward")] == [1, 2, 3, 4, 5] for rid in children.run_id)
    before = {r.info.run_id: r.info.end_time for r in c.search_runs([c.get_experiment_by_name("t").experiment_id])}
    assert log() == parent
    assert {r.info.run_id: r.info.end_time for r in c.search_runs([c.get_experiment_by_name("t").experiment_id])} == before


@pytest.mark.slow  # the app-level twin of the in-process comparison test above; slow for CI's 15 minutes
@pytest.mark.timeout(700)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_hexdesign_compare_run_again_has_one_mlflow_parent_and_logs_nothing_new(tmp_path):
    from tests.test_compare_resume import TINY as TINY_COMPARE

    uri = f"sqlite:///{tmp_path}/ml.db"
    args = [*[o for o in TINY_COMPARE if o != "compare.tracking.enabled=false"], f"compare.tracking.tracking_uri={uri}",
            f"compare.tracking.artifact_root={tmp_path}/art", "compare.tracking.experiment=cmp", f"hydra.run.dir={tmp_path}/run"]
    cmd = [sys.executable, "-m", "hexdesign.apps.compare", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    c = MlflowClient(uri)
    exp = c.get_experiment_by_name("cmp").experiment_id
    first = {x.info.run_id: (x.info.status, x.info.end_time) for x in c.search_runs([exp])}
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert {x.info.run_id: (x.info.status, x.info.end_time) for x in c.search_runs([exp])} == first  # nothing new, nothing moved
    parent = json.loads((tmp_path / "run" / "summary.json").read_text())["mlflow_run_id"]
    assert f"MLflow run {parent}" in r.stdout and len(first) == 1 + 3 * 2 * 2  # the parent, 3 designs x 2 variants x 2 repeats
    assert all(status == "FINISHED" for status, _ in first.values())
