"""Resumable evaluations: a run stopped anywhere and started again with the same checkpoint file ends
with bitwise the result of one that was never interrupted (CPU), in process and as a SIGKILLed app."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from hexdesign.design.build import build_airframe
from hexdesign.evaluation.config import EvaluationConfig
from hexdesign.evaluation.halving import AirframeEvaluator
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from tests.rlutil import tiny_cfg

PROTOCOL = EvaluationConfig(name="tiny", seeds=3, epochs=[3, 2, 2], keep=[2, 1, 1], ranking_episodes=16, final_episodes=32, log_every=1)
RUN_ONLY = ("wall_time_s", "timings_s", "mlflow_run_id")  # seconds differ between any two runs, resumed or not; each folder's run is its own


class Stop(Exception):
    pass


def comparable(res) -> dict:
    """Everything an evaluation reports but its wall times: scores, per-seed records, curves, the kept policy."""
    out = {k: v for k, v in res.__dict__.items() if k not in (*RUN_ONLY, "policy")}
    out["policy"] = None if res.policy is None else {k: v.tolist() if torch.is_tensor(v) else v for k, v in res.policy.items()}
    return out


@pytest.fixture
def evaluator():
    return AirframeEvaluator(TaskConfig(gate_size_m=1.5, jump_probability=0.0), MotorConfig(), SimConfig(),
                             tiny_cfg(envs_per_seed=32, minibatch_size=64, curriculum_start=2, curriculum_length=4), PROTOCOL)


@pytest.fixture
def airframes(design_of, constants):
    return [build_airframe(design_of(n), constants).airframe for n in ("planar", "franchi")]


def stop_after(epochs: int):
    seen = []

    def progress(trainer, stats):
        seen.append(1)
        if len(seen) == epochs:
            raise Stop

    return progress


def test_an_evaluation_stopped_in_every_stage_resumes_to_the_same_result(evaluator, airframes, tmp_path, monkeypatch):
    """Two airframes trained together, three stages; stopped within each stage, in the final measurement and
    once resumed twice: every continuation equals the straight run, and trains only what the last boundary left."""
    straight = [comparable(r) for r in evaluator.evaluate_many(airframes, checkpoint=tmp_path / "straight.pt")]
    assert all(r["hover_feasible"] for r in straight) and sorted(len(s["task_performance"]) for s in straight[0]["seeds"]) == [1, 2, 3]
    assert straight == [comparable(r) for r in evaluator.evaluate_many(airframes)]  # a checkpoint changes nothing
    # epochs each interrupted run trained before it stopped -> epochs left for the run that finishes
    # (stages of 3, 2, 2 epochs; a stop inside a stage loses that stage's epochs so far)
    for stops, left in (([1], 7), ([4], 4), ([6], 2), ([7], 2), ([2, 4, 3], 2)):
        ckpt = tmp_path / f"stop{'-'.join(map(str, stops))}.pt"
        for epochs in stops:
            with pytest.raises(Stop):
                evaluator.evaluate_many(airframes, progress=stop_after(epochs), checkpoint=ckpt)
        counted = []
        resumed = evaluator.evaluate_many(airframes, progress=lambda tr, st, counted=counted: counted.append(1), checkpoint=ckpt)
        assert [comparable(r) for r in resumed] == straight, stops
        assert len(counted) == left, stops
    measure = evaluator.measure_runs

    def fails_in_the_final_measurement(afs, model, episodes, seed):
        if seed == 99_999:
            raise Stop
        return measure(afs, model, episodes, seed)

    monkeypatch.setattr(evaluator, "measure_runs", fails_in_the_final_measurement)
    with pytest.raises(Stop):
        evaluator.evaluate_many(airframes, checkpoint=tmp_path / "final.pt")
    monkeypatch.undo()
    counted = []
    resumed = evaluator.evaluate_many(airframes, progress=lambda tr, st, counted=counted: counted.append(1), checkpoint=tmp_path / "final.pt")
    assert [comparable(r) for r in resumed] == straight and counted == []


def test_a_resumed_evaluation_tells_its_caller_every_boundary_again(evaluator, airframes, tmp_path):
    """A study retries an interrupted batch under new trials, which hold none of the first attempt's rung reports: the
    resumed evaluation asks `stop` again for every boundary passed before the kill (a design pruned there included),
    in the first order, with the first scores, and keeps the decisions taken; the result is the straight run's."""
    def recorder():
        calls = []

        def stop(j, epochs, score):
            calls.append((j, epochs, score))
            return j == 1 and epochs == 3  # franchi stopped at the first boundary

        return stop, calls

    stop, straight_calls = recorder()
    straight = [comparable(r) for r in evaluator.evaluate_many(airframes, stop=stop)]
    assert [c[:2] for c in straight_calls] == [(0, 3), (1, 3), (0, 5)] and straight[1]["pruned"]
    for killed_after, replayed in ((4, 2), (6, 3)):  # inside the second stage (one boundary passed), the third (both)
        ckpt = tmp_path / f"k{killed_after}.pt"
        with pytest.raises(Stop):
            evaluator.evaluate_many(airframes, progress=stop_after(killed_after), checkpoint=ckpt, stop=recorder()[0])
        stop, calls = recorder()
        # a replayed boundary answered "stop" changes nothing: the decision taken there stands
        resumed = [comparable(r) for r in evaluator.evaluate_many(
            airframes, checkpoint=ckpt, stop=lambda *a, stop=stop, calls=calls, n=replayed: stop(*a) or len(calls) <= n)]
        assert calls == straight_calls, killed_after
        assert resumed == straight, killed_after


def test_a_checkpoint_of_another_evaluation_is_ignored_and_replaced(evaluator, airframes, tmp_path, caplog):
    ckpt = tmp_path / "c.pt"
    with pytest.raises(Stop):
        evaluator.evaluate_many(airframes, progress=stop_after(4), checkpoint=ckpt)
    other = AirframeEvaluator(evaluator.task, evaluator.motor, evaluator.sim_cfg, replace(evaluator.ppo, lr=1e-3), evaluator.protocol)
    fresh = [comparable(r) for r in other.evaluate_many(airframes)]
    with caplog.at_level("WARNING"):
        assert [comparable(r) for r in other.evaluate_many(airframes, checkpoint=ckpt)] == fresh
    assert "checkpoint of another evaluation" in caplog.text
    from hexdesign.evaluation.checkpoint import fingerprint

    mine = fingerprint(other.task, other.motor, other.sim_cfg, other.ppo, other.protocol, airframes, [0, 0])
    assert torch.load(ckpt, weights_only=True)["fingerprint"] == mine  # replaced by the one that ran


def test_a_checkpoint_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    """A failure while writing leaves the previous checkpoint and no temporary file."""
    from hexdesign.evaluation import checkpoint

    path = tmp_path / "c.pt"
    checkpoint.save(path, {"fingerprint": "a", "x": torch.ones(3)})
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask  # as open() would make it, not mkstemp's 0600

    def broken(obj, f):
        f.write(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", broken)
    with pytest.raises(OSError):
        checkpoint.save(path, {"fingerprint": "a", "x": torch.zeros(3)})
    monkeypatch.undo()
    assert torch.equal(checkpoint.load(path, "a")["x"], torch.ones(3)) and sorted(p.name for p in tmp_path.iterdir()) == ["c.pt"]
    path.write_bytes(b"not a checkpoint")
    assert checkpoint.load(path, "a") is None


# ---------------------------------------------------------------------------------------------- the app, SIGKILLed
TINY_APP = ["design=planar", "evaluation=smoke", "evaluation.seeds=3", "evaluation.epochs=[4,3,3]", "evaluation.keep=[2,1,1]",
            "evaluation.ranking_episodes=16", "evaluation.final_episodes=32", "evaluation.log_every=1", "baseline_episodes=8",
            "ppo.envs_per_seed=64", "ppo.minibatch_size=256", "ppo.hidden=[16,16]"]


def _evaluate_cmd(out: Path) -> list[str]:
    return [sys.executable, "-m", "hexdesign.apps.evaluate", f"hydra.run.dir={out}", *TINY_APP]


def _env() -> dict:
    root = str(Path(__file__).resolve().parents[1])
    return {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.path.join(root, "plugins"), os.environ.get("PYTHONPATH", "")])}


def _summary(out: Path) -> dict:
    s = json.loads((out / "summary.json").read_text())
    return {k: v for k, v in s.items() if k not in RUN_ONLY}


def _killed_then_resumed(out: Path, kill_after_s: float) -> tuple[dict, bool]:
    p = subprocess.Popen(_evaluate_cmd(out), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        p.wait(timeout=kill_after_s)
        killed = False
    except subprocess.TimeoutExpired:
        p.send_signal(signal.SIGKILL)
        p.wait()
        killed = True
    r = subprocess.run(_evaluate_cmd(out), env=_env(), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return _summary(out), killed and (out / "checkpoint.pt").exists()


def _straight(tmp_path: Path) -> tuple[dict, float]:
    t0 = time.perf_counter()
    r = subprocess.run(_evaluate_cmd(tmp_path / "straight"), env=_env(), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return _summary(tmp_path / "straight"), time.perf_counter() - t0


@pytest.mark.timeout(1300)
def test_the_app_killed_at_a_random_instant_resumes_to_the_same_summary(tmp_path):
    straight, seconds = _straight(tmp_path)
    summary, _ = _killed_then_resumed(tmp_path / "killed", random.Random().uniform(0.3, 0.9) * seconds)
    assert summary == straight


@pytest.mark.slow
@pytest.mark.timeout(3000)
def test_the_app_killed_at_many_random_instants_resumes_to_the_same_summary(tmp_path):
    straight, seconds = _straight(tmp_path)
    rng = random.Random()
    resumed_from_a_checkpoint = 0
    for k in range(6):
        summary, had = _killed_then_resumed(tmp_path / f"killed{k}", rng.uniform(0.05, 1.0) * seconds)
        assert summary == straight, k
        resumed_from_a_checkpoint += had
    assert resumed_from_a_checkpoint >= 2  # the kills fell after a boundary often enough to test the resume


# ---------------------------------------------------------------------------------------------- studies
class Killed(BaseException):
    """Stands for SIGKILL inside a study's evaluation: not an Exception, so nothing catches it on the way out."""


def dies_at_epoch(monkeypatch, n: int, epochs: list):
    """BatchedPPO.train_epoch records each epoch in `epochs` and raises Killed at the n-th call; the original returned."""
    from hexdesign.rl.ppo import BatchedPPO

    train_epoch = BatchedPPO.train_epoch

    def dies(self):
        epochs.append(self.epoch)
        if len(epochs) == n:
            raise Killed
        return train_epoch(self)

    monkeypatch.setattr(BatchedPPO, "train_epoch", dies)
    return train_epoch


def test_a_retried_study_batch_resumes_from_its_checkpoint_and_removes_it_once_recorded(tmp_path, design_of, constants, monkeypatch):
    from hexdesign.optimize.airframe_objective import AirframeObjective
    from hexdesign.rl.ppo import BatchedPPO

    ev = AirframeEvaluator(TaskConfig(gate_size_m=1.5, jump_probability=0.0), MotorConfig(), SimConfig(),
                           tiny_cfg(envs_per_seed=16, minibatch_size=32), replace(PROTOCOL, seeds=2, epochs=[2, 2, 1], keep=[2, 1, 1]))
    planar = [0.5] * 15  # hex15's encoding of a design that hovers
    rng = torch.Generator().manual_seed(0)
    xs = [planar, (0.4 + 0.2 * torch.rand(15, generator=rng)).tolist()]
    make = lambda folder: AirframeObjective(design_of("hex15"), constants, ev, tmp_path / folder, render=False, checkpoint_dir=tmp_path / "ckpt")
    straight = make("straight").evaluate(xs, names=["trial-0000", "trial-0001"])
    epochs = []
    train_epoch = dies_at_epoch(monkeypatch, 3, epochs)  # in the second stage
    saves = []
    with pytest.raises(Killed):
        make("first").evaluate(xs, names=["trial-0002", "trial-0003"], on_saved=saves.append)
    assert len(list((tmp_path / "ckpt").glob("batch-*.pt"))) == 1 and saves == [1]  # the study hears of the kept boundary
    epochs.clear()
    monkeypatch.setattr(BatchedPPO, "train_epoch", lambda self: epochs.append(self.epoch) or train_epoch(self))
    retried = make("retry").evaluate(xs, names=["trial-0004", "trial-0005"])  # the study's retry: new trial numbers
    assert epochs == [2, 3, 4]  # the first stage (epochs 0, 1) was not trained again
    assert [o.value for o in retried] == [o.value for o in straight] and any(o.feasible for o in straight)
    for a, b in zip(straight, retried):
        assert {k: v for k, v in a.metrics.items() if k != "wall_time_s"} == {k: v for k, v in b.metrics.items() if k != "wall_time_s"}
        assert a.curves == b.curves
    assert not list((tmp_path / "ckpt").glob("*.pt"))  # recorded: the checkpoint is gone


def test_a_study_retrying_a_batch_from_its_checkpoint_keeps_every_rung_on_record(tmp_path, design_of, constants, monkeypatch):
    """Multi-fidelity with checkpoints: killed in the second stage after a boundary was reported, the retried batch
    (new trials) continues from its checkpoint and its trials still hold every rung value the pruner compares;
    the storage ends as the uninterrupted study's."""
    from hexdesign.optimize.airframe_objective import AirframeObjective
    from hexdesign.optimize.config import OptimizerConfig, StageConfig
    from hexdesign.optimize.study import StudyRunner
    from tests.test_multifidelity import decisions

    ev = AirframeEvaluator(TaskConfig(gate_size_m=1.5, jump_probability=0.0), MotorConfig(), SimConfig(),
                           tiny_cfg(envs_per_seed=16, minibatch_size=32), replace(PROTOCOL, seeds=2, epochs=[2, 2, 1], keep=[2, 1, 1]))

    def runner(folder):
        obj = AirframeObjective(design_of("hex15"), constants, ev, tmp_path / folder / "art", render=False, checkpoint_dir=tmp_path / folder / "ckpt")
        cfg = OptimizerConfig(stages=[StageConfig(name="s", kind="sobol", budget=2, pruner="successive_halving", reduction_factor=2)],
                              storage=f"sqlite:///{tmp_path / folder}/o.db", study_name="mf", batch_size=2)
        return StudyRunner(obj, cfg, 15, heartbeat_s=1)

    (tmp_path / "straight").mkdir()
    straight = runner("straight")
    straight.run()
    (tmp_path / "killed").mkdir()
    dies_at_epoch(monkeypatch, 3, [])  # in the second stage, after the first boundary was reported
    with pytest.raises(Killed):
        runner("killed").run()
    monkeypatch.undo()
    (tmp_path / "killed" / "ckpt" / "batch-given-up.pt").write_bytes(b"")  # a batch given up after its last interruption
    resumed = runner("killed")
    resumed.run()
    assert decisions(resumed) == decisions(straight)
    assert not list((tmp_path / "killed" / "ckpt").iterdir())  # the study ended: no checkpoint is left behind
    assert len(resumed.counted("s")) == 2
    for t in resumed.counted("s"):  # each design reached the first boundary (at 2 epochs) and holds it
        assert 2 in t.intermediate_values and "completed_rung_0" in t.system_attrs, t.number


STUDY = ["experiment=smoke", "tracking=none", "optimizer.stages=[{name: s, kind: sobol, budget: 2}]", "reference_design=null",
         "evaluation.seeds=2", "evaluation.epochs=[6,6]", "evaluation.keep=[1,1]", "evaluation.ranking_episodes=8",
         "evaluation.final_episodes=16", "ppo.envs_per_seed=64", "ppo.minibatch_size=256", "heartbeat_s=1"]


def _study_cmd(folder: Path, run: str) -> list[str]:
    return [sys.executable, "-m", "hexdesign.apps.optimize", *STUDY, f"optimizer.storage=sqlite:///{folder}/smoke.db",
            f"hydra.run.dir={folder}/{run}"]


def _values_by_slot(folder: Path) -> dict:
    import optuna

    trials = optuna.load_study(study_name="smoke", storage=f"sqlite:///{folder}/smoke.db").get_trials()
    return {t.user_attrs["slot"]: t.value for t in trials if t.state == optuna.trial.TrialState.COMPLETE}


@pytest.mark.slow
@pytest.mark.timeout(2000)
def test_a_study_killed_after_a_stage_boundary_retries_the_slot_from_its_checkpoint(tmp_path):
    straight = subprocess.run(_study_cmd(tmp_path / "straight", "run"), env=_env(), capture_output=True, text=True, timeout=600)
    assert straight.returncode == 0, straight.stderr[-3000:]
    folder = tmp_path / "killed"
    p = subprocess.Popen(_study_cmd(folder, "run1"), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 500
    while not list((folder / "smoke-checkpoints" / "smoke").glob("batch-*.pt")) and time.time() < deadline and p.poll() is None:
        time.sleep(0.05)
    assert p.poll() is None, "the study ended before its first stage boundary"
    p.send_signal(signal.SIGKILL)
    p.wait()
    again = subprocess.run(_study_cmd(folder, "run2"), env=_env(), capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "resuming the evaluation from" in (folder / "run2" / "optimize.log").read_text() + again.stderr
    assert _values_by_slot(folder) == _values_by_slot(tmp_path / "straight") and len(_values_by_slot(folder)) == 2
    assert not list((folder / "smoke-checkpoints" / "smoke").glob("*.pt"))


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_a_cuda_evaluation_resumes_to_the_same_result(evaluator, airframes, tmp_path):
    """On CUDA (graphed rollouts and updates, captured anew after the resume) the continuation matches the
    straight run to float tolerance: the checkpoint's Adam step count, moments and generators land on the GPU."""
    import numpy as np

    cuda = AirframeEvaluator(evaluator.task, evaluator.motor, replace(evaluator.sim_cfg, device="cuda"), evaluator.ppo, evaluator.protocol)
    straight = cuda.evaluate_many(airframes)
    with pytest.raises(Stop):
        cuda.evaluate_many(airframes, progress=stop_after(4), checkpoint=tmp_path / "c.pt")
    resumed = cuda.evaluate_many(airframes, checkpoint=tmp_path / "c.pt")
    for a, b in zip(straight, resumed):
        assert [s["seed"] for s in a.seeds if s["kept"]] == [s["seed"] for s in b.seeds if s["kept"]]
        np.testing.assert_allclose(b.task_performance, a.task_performance, rtol=1e-4, atol=1e-4)
        for seed, curve in a.curves.items():
            for pa, pb in zip(curve, b.curves[seed]):
                np.testing.assert_allclose([pb[k] for k in ("reward", "lr")], [pa[k] for k in ("reward", "lr")], rtol=1e-3, atol=1e-4)
