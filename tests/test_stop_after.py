"""A worker's time budget (stop_after_s, a Slurm --time limit or a GPU lease): it starts no batch past the deadline,
nor one that at the pace of its last batch would end past it; it pauses with nothing lost or repeated, and the same
command resumes the study to the result of one never paused."""

import json
import subprocess
import sys

import numpy as np
import pytest

import hexdesign.optimize.study as study_mod
from hexdesign.errors import ConfigError
from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.objective import AnalyticObjective
from hexdesign.optimize.study import StudyRunner


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class Timed(AnalyticObjective):
    """Each batch advances the fake clock by its cost (seconds per design, drawn per batch: batches of uneven length)."""

    def __init__(self, clock, rng, **kw):
        super().__init__(**kw)
        self.clock, self.rng, self.batches = clock, rng, []  # (start, cost, designs) of each batch

    def evaluate(self, xs, names=None):
        cost = float(self.rng.uniform(1.0, 20.0)) * len(xs)
        self.batches.append((self.clock.now, cost, len(xs)))
        self.clock.now += cost
        return super().evaluate(xs, names)


def _cfg(path, batch=1):
    stages = [StageConfig(name="sobol", kind="sobol", budget=10), StageConfig(name="bo", kind="tpe", budget=14, n_startup=2)]
    return OptimizerConfig(stages=stages, storage=f"sqlite:///{path}/s.db", study_name="t", batch_size=batch)


def _counted(runner):
    return {(t.user_attrs["stage"], t.user_attrs["slot"]): t.value for s in ("sobol", "bo") for t in runner.counted(s)}


def _with_claim_costs(runner, clock, rng, claims, high=10.0):
    """Each claim (drawing the batch's designs: a GP's fit) costs fake seconds too; recorded as (check time, cost)."""
    claim = runner._claim

    def costly():
        cost = float(rng.uniform(0.0, high))
        claims.append((clock.now, cost))
        clock.now += cost
        return claim()

    runner._claim = costly


@pytest.mark.parametrize("seed", range(16))
def test_no_batch_starts_past_the_deadline_nor_one_that_would_end_past_it_at_the_slowest_pace(tmp_path, monkeypatch, seed):
    rng = np.random.default_rng(seed)
    clock = Clock()
    monkeypatch.setattr(study_mod, "clock", clock)
    batch = int(rng.integers(1, 4))
    budget = float(rng.uniform(0.0, 300.0))
    obj = Timed(clock, rng, dim=3, infeasible_below=0.0)
    r = StudyRunner(obj, _cfg(tmp_path, batch), 3, heartbeat_s=1, deadline=budget)
    claims = []
    _with_claim_costs(r, clock, rng, claims)
    r.run()
    evaluated = obj.batches  # (start, cost, designs) of each evaluated batch, in order
    assert all(start < budget for start, _, _ in evaluated), (evaluated, budget)
    slowest = 0.0
    for i, (_, cost, n) in enumerate(evaluated):
        check, claim_cost = claims[i]
        if i:  # at its check, a full batch at the slowest per-design pace so far (claims included) fitted
            assert check + slowest * batch <= budget + 1e-9, (i, claims, evaluated, budget)
        slowest = max(slowest, (claim_cost + cost) / n)
    done = len(_counted(r))
    assert r.paused == (done < 24), (done, r.paused)
    if r.paused:  # it stopped for the rule, not earlier: a claim that ended past the deadline, or at its last check
        if len(claims) > len(evaluated):  # the claim was given back
            assert claims[-1][0] + claims[-1][1] >= budget, (claims, evaluated, budget)
        else:  # its last check came when the last batch ended (nothing else moves the clock)
            assert clock.now >= budget or clock.now + slowest * batch > budget, (claims, evaluated, budget)
    ledger_slots = [s for st in ("sobol", "bo") for s in r.ledger.slots(st).values()]
    assert all(s.state == "done" or s.owner is None for s in ledger_slots) and not r.running()
    assert all(s.interruptions == 0 for s in ledger_slots)  # a slot given back unevaluated is no interruption
    # the same study resumed without a budget ends with every slot evaluated once, the paused ones never repeated
    before = _counted(r)
    obj2 = Timed(clock, rng, dim=3, infeasible_below=0.0)
    r2 = StudyRunner(obj2, _cfg(tmp_path, batch), 3, heartbeat_s=1)
    r2.run()
    after = _counted(r2)
    assert not r2.paused and len(after) == 24 and all(after[k] == v for k, v in before.items())
    assert sum(n for _, _, n in obj2.batches) == 24 - len(before)  # each design evaluated once over both runs
    assert not r2.running()


def test_a_claim_that_ends_past_the_deadline_gives_its_slots_back_unevaluated(tmp_path, monkeypatch):
    """The first batch has no pace to go by: when drawing it (a GP's fit) ends past the deadline, nothing is evaluated
    and its slots wait, designs kept, for the next worker."""
    clock = Clock()
    monkeypatch.setattr(study_mod, "clock", clock)
    rng = np.random.default_rng(0)
    obj = Timed(clock, rng, dim=3, infeasible_below=0.0)
    r = StudyRunner(obj, _cfg(tmp_path, 3), 3, heartbeat_s=1, deadline=8.0)
    claims = []
    _with_claim_costs(r, clock, rng, claims, high=0.0)
    claim = r._claim
    r._claim = lambda: (setattr(clock, "now", clock.now + 10.0), claim())[1]
    r.run()
    assert r.paused and obj.batches == [] and not r.running()
    slots = r.ledger.slots("sobol")
    assert len(slots) == 3 and all(s.owner is None and s.state != "done" and s.interruptions == 0 and s.design for s in slots.values())
    designs = {k: s.design["xi"] for k, s in slots.items()}
    r2 = StudyRunner(Timed(clock, rng, dim=3, infeasible_below=0.0), _cfg(tmp_path, 3), 3, heartbeat_s=1)
    r2.run()
    assert len(_counted(r2)) == 24
    assert all(r2.ledger.slots("sobol")[k].design["xi"] == xi for k, xi in designs.items())  # the same designs, evaluated once


def test_two_workers_under_one_deadline_each_stop_and_lose_nothing(tmp_path, monkeypatch):
    """Workers of one study paused at their deadlines leave no slot held or trial RUNNING; a third run finishes it."""
    clock = Clock()
    monkeypatch.setattr(study_mod, "clock", clock)
    rng = np.random.default_rng(5)
    for _ in range(2):  # one after another on the same storage, each with its own budget from its start
        start = clock.now
        r = StudyRunner(Timed(clock, rng, dim=3, infeasible_below=0.0), _cfg(tmp_path, 2), 3, heartbeat_s=1, deadline=start + 60.0)
        r.run()
        assert r.paused and not r.running()
        assert all(s.state == "done" or s.owner is None for st in ("sobol", "bo") for s in r.ledger.slots(st).values())
    r = StudyRunner(Timed(clock, rng, dim=3, infeasible_below=0.0), _cfg(tmp_path, 2), 3, heartbeat_s=1)
    r.run()
    assert len(_counted(r)) == 24 and not r.paused


def test_the_app_pauses_with_exit_0_a_paused_summary_and_mlflow_run_and_the_same_command_resumes(tmp_path):
    """The budget counts from the process's start: 1 us is spent before the study opens, so nothing is evaluated."""
    import mlflow

    db, uri = f"sqlite:///{tmp_path}/a.db", f"sqlite:///{tmp_path}/m.db"
    base = [sys.executable, "-m", "hexdesign.apps.optimize", "experiment=analytic", f"optimizer.storage={db}", "objective.delay_s=0.05",
            "tracking=mlflow", f"tracking.tracking_uri={uri}", f"tracking.artifact_root={tmp_path}/art",
            "optimizer.stages=[{name: sobol, kind: sobol, budget: 6, patience: 0, seed: 0}, {name: tpe, kind: tpe, budget: 6, patience: 0, seed: 0}]"]
    first = subprocess.run([*base, "stop_after_s=0.000001", f"hydra.run.dir={tmp_path}/r1"], capture_output=True, text=True, timeout=240)
    assert first.returncode == 0, first.stderr[-2000:]
    s1 = json.loads((tmp_path / "r1" / "summary.json").read_text())
    assert s1["paused"] is True and sum(s1["n_evaluations"].values()) == 0
    assert "paused at stop_after_s=1e-06: the same command resumes" in first.stdout + first.stderr
    parent = mlflow.tracking.MlflowClient(uri).get_run(s1["mlflow_parent_run_id"])
    assert parent.info.status == "KILLED" and parent.data.tags["study_state"] == "paused"
    second = subprocess.run([*base, f"hydra.run.dir={tmp_path}/r2"], capture_output=True, text=True, timeout=240)
    assert second.returncode == 0, second.stderr[-2000:]
    s2 = json.loads((tmp_path / "r2" / "summary.json").read_text())
    assert s2["paused"] is False and s2["n_evaluations"] == {"sobol": 6, "tpe": 6}
    assert s2["cost"]["runs"] == 2 and s2["mlflow_parent_run_id"] == s1["mlflow_parent_run_id"]
    parent = mlflow.tracking.MlflowClient(uri).get_run(s1["mlflow_parent_run_id"])
    assert parent.info.status == "FINISHED" and parent.data.tags["study_state"] == "finished"


def test_the_process_age_counts_from_the_process_start():
    code = "import time; time.sleep(1.0); from hexdesign.optimize.ledger import process_age_s; print(process_age_s())"
    age = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True).stdout)
    assert 1.0 <= age < 60.0


def test_a_ctrl_c_during_the_bookkeeping_waits_for_it_then_ends_the_app():
    """interrupts.deferred: SIGINT inside the block is recorded, not raised; leaving the block raises it once."""
    import os
    import signal

    from hexdesign import interrupts

    interrupts.install()
    done = []
    try:
        with pytest.raises(KeyboardInterrupt):
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGINT)
                done.append("bookkeeping")  # reached: the signal did not cut the block
        assert done == ["bookkeeping"]
        with pytest.raises(KeyboardInterrupt):  # the handler is back: a later Ctrl-C raises at once
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):
                pass
    finally:
        interrupts.install()  # a fresh request flag for the tests after this one
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.mark.parametrize("value", [-1, float("nan"), float("inf")])
def test_a_negative_or_non_finite_budget_is_refused(value):
    from hexdesign.config import OptimizeConfig

    cfg = OptimizeConfig()
    cfg.stop_after_s = value
    with pytest.raises(ConfigError, match="stop_after_s"):
        cfg.validate()
