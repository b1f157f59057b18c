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
        self.clock, self.rng, self.batches = clock, rng, []

    def evaluate(self, xs, names=None):
        cost = float(self.rng.uniform(1.0, 20.0)) * len(xs)
        self.batches.append((self.clock.now, cost))
        self.designs = getattr(self, "designs", 0) + len(xs)
        self.clock.now += cost
        return super().evaluate(xs, names)


def _cfg(path, batch=1):
    stages = [StageConfig(name="sobol", kind="sobol", budget=10), StageConfig(name="bo", kind="tpe", budget=14, n_startup=2)]
    return OptimizerConfig(stages=stages, storage=f"sqlite:///{path}/s.db", study_name="t", batch_size=batch)


def _counted(runner):
    return {(t.user_attrs["stage"], t.user_attrs["slot"]): t.value for s in ("sobol", "bo") for t in runner.counted(s)}


@pytest.mark.parametrize("seed", range(12))
def test_no_batch_starts_past_the_deadline_or_would_end_past_it_at_the_last_batchs_pace(tmp_path, monkeypatch, seed):
    rng = np.random.default_rng(seed)
    clock = Clock()
    monkeypatch.setattr(study_mod, "clock", clock)
    batch = int(rng.integers(1, 4))
    budget = float(rng.uniform(0.0, 300.0))
    obj = Timed(clock, rng, dim=3, infeasible_below=0.0)
    r = StudyRunner(obj, _cfg(tmp_path, batch), 3, heartbeat_s=1, deadline=budget)
    r.run()
    starts = [s for s, _ in obj.batches]
    for i, (start, _) in enumerate(obj.batches):
        assert start < budget, (i, obj.batches, budget)
        if i:  # the previous batch's cost, added to this one's start, stayed within the budget
            assert start + obj.batches[i - 1][1] <= budget, (i, obj.batches, budget)
    done = len(_counted(r))
    assert r.paused == (done < 24), (done, r.paused)
    if r.paused:  # it stopped for the rule, not earlier: the next batch at the last one's pace would have ended past it
        last = obj.batches[-1][1] if obj.batches else 0.0
        assert clock.now >= budget or clock.now + last > budget, (starts, budget)
    # the same study resumed without a budget ends with every slot evaluated once, the paused ones never repeated
    before = _counted(r)
    obj2 = Timed(clock, rng, dim=3, infeasible_below=0.0)
    r2 = StudyRunner(obj2, _cfg(tmp_path, batch), 3, heartbeat_s=1)
    r2.run()
    after = _counted(r2)
    assert not r2.paused and len(after) == 24 and all(after[k] == v for k, v in before.items())
    assert getattr(obj2, "designs", 0) == 24 - len(before)  # each design evaluated once over both runs
    assert not r2.running()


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


def test_the_app_pauses_with_exit_0_a_paused_summary_and_the_same_command_resumes(tmp_path):
    db = f"sqlite:///{tmp_path}/a.db"
    base = [sys.executable, "-m", "hexdesign.apps.optimize", "experiment=analytic", f"optimizer.storage={db}", "objective.delay_s=0.2"]
    first = subprocess.run([*base, "stop_after_s=0.000001", f"hydra.run.dir={tmp_path}/r1"], capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    s1 = json.loads((tmp_path / "r1" / "summary.json").read_text())
    assert s1["paused"] is True and sum(s1["n_evaluations"].values()) == 0  # past its budget before the first batch
    assert "paused at stop_after_s=1e-06: the same command resumes" in first.stdout + first.stderr
    second = subprocess.run([*base, f"hydra.run.dir={tmp_path}/r2"], capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr[-2000:]
    s2 = json.loads((tmp_path / "r2" / "summary.json").read_text())
    assert s2["paused"] is False and s2["n_evaluations"] == {"sobol": 8, "bo": 12, "cmaes": 24}
    assert s2["cost"]["runs"] == 2


@pytest.mark.parametrize("value", [-1, float("nan"), float("inf")])
def test_a_negative_or_non_finite_budget_is_refused(value):
    from hexdesign.config import OptimizeConfig

    cfg = OptimizeConfig()
    cfg.stop_after_s = value
    with pytest.raises(ConfigError, match="stop_after_s"):
        cfg.validate()
