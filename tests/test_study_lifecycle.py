"""The trial life cycle: a worker dying at any phase of an evaluation loses nothing and repeats nothing;
interrupted outcomes are retried; several workers stop exactly at the budgets; storages without the
ledger are refused."""

import logging
import threading

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState

import hexdesign.optimize.study as study_mod
from hexdesign.errors import ConfigError
from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.objective import AnalyticObjective, Outcome
from hexdesign.optimize.study import StudyRunner
from tests.study_postgres import fresh_database, postgres_url  # noqa: F401

STAGES = [{"name": "sobol", "kind": "sobol", "budget": 4}, {"name": "gp", "kind": "gp", "budget": 3},
          {"name": "cmaes", "kind": "cmaes", "budget": 4, "popsize": 2, "sigma0": 0.2}]
BUDGETS = {s["name"]: s["budget"] for s in STAGES}


class Killed(BaseException):
    """A worker's death in-process: nothing after it runs (its Lease forgets its token, like a dead pid)."""


class Counting(AnalyticObjective):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.seen = []

    def evaluate(self, xs, names=None):
        self.seen += [tuple(np.round(x, 12)) for x in xs]
        return super().evaluate(xs)


def make(tmp_path, storage=None, objective=None, batch=1, stages=STAGES, name="s", feasible_only=True):
    cfg = OptimizerConfig(stages=[StageConfig(**s) for s in stages], storage=storage or f"sqlite:///{tmp_path}/o.db",
                          study_name=name, batch_size=batch, feasible_only=feasible_only)
    return StudyRunner(objective or Counting(dim=3), cfg, 3, heartbeat_s=1)


def kill_at(monkeypatch, phase, nth):
    arrivals = {"n": 0}

    def hook(p):
        if p == phase:
            arrivals["n"] += 1
            if arrivals["n"] == nth:
                raise Killed(p)

    monkeypatch.setattr(study_mod, "pause_point", hook)


def assert_exact(r, budgets=BUDGETS):
    trials = r.study.get_trials(deepcopy=False)
    counted = {s: r.counted(s) for s in budgets}
    assert {s: len(c) for s, c in counted.items()} == budgets
    assert not [t for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    designs = [tuple(sorted(t.params.items())) for c in counted.values() for t in c]
    assert len(designs) == len(set(designs))  # no design evaluated (and recorded) twice
    cma = [(t.user_attrs["generation"], t.user_attrs["index"]) for t in counted.get("cmaes", [])]
    assert len(cma) == len(set(cma))
    return trials


# (phase, arrival): the arrival number lands the kill in sobol (1-4), gp (5-7) or cmaes (8-11)
CASES = [(p, 6) for p in ("claim", "ask", "created", "mlflow_start", "evaluate", "telling", "mlflow_end", "tell", "told")]
CASES += [("generation", 1), ("generation", 3)]
CASES += [("ask", 2), ("created", 2), ("telling", 2), ("ask", 9), ("evaluate", 9), ("tell", 9)]


@pytest.mark.parametrize("phase,nth,backend", [(p, n, "sqlite") for p, n in CASES] +
                         [(p, 6, "postgresql") for p in ("ask", "evaluate", "telling", "tell")])
def test_a_worker_killed_in_any_phase_loses_and_repeats_nothing(tmp_path, monkeypatch, caplog, request, phase, nth, backend):
    storage = request.getfixturevalue("fresh_database") if backend == "postgresql" else None
    obj = Counting(dim=3)
    dead = make(tmp_path, storage, objective=obj)
    kill_at(monkeypatch, phase, nth)
    with pytest.raises(Killed):
        dead.run()
    before = {t.number: (t.params, t.value) for t in dead.study.get_trials() if t.state == TrialState.COMPLETE}
    monkeypatch.setattr(study_mod, "pause_point", lambda p: None)
    caplog.set_level(logging.INFO, logger=study_mod.__name__)
    caplog.clear()
    r = make(tmp_path, storage, objective=obj)
    r.run()  # at once: the dead worker's slots are taken over without waiting for a lease to expire
    line = [x.getMessage() for x in caplog.records if x.getMessage().startswith("resumed study")]
    assert len(line) == 1
    trials = assert_exact(r)
    after = {t.number: (t.params, t.value) for t in trials}
    assert all(after[n] == v for n, v in before.items())  # nothing finished changed
    durable = phase in ("telling", "mlflow_end", "tell", "told")
    if durable:  # the outcome was on record: told without evaluating the design again
        assert "1 results recovered" in line[0]
    elif phase in ("created", "mlflow_start", "evaluate"):  # its design retried with the same params
        assert "1 interrupted evaluations to retry" in line[0]
        stale = [t for t in trials if t.state == TrialState.FAIL and t.user_attrs.get("interrupted")]
        assert len(stale) == 1 and tuple(sorted(stale[0].params.items())) in {tuple(sorted(t.params.items())) for t in r.trials()}
    assert len(obj.seen) == len(set(obj.seen)) == sum(BUDGETS.values())  # each design evaluated once, the retried one included


def test_interrupted_outcomes_are_retried_with_the_same_params_not_counted(tmp_path):
    class Flaky(Counting):
        def evaluate(self, xs, names=None):
            out = super().evaluate(xs)
            return [Outcome(None, interrupted=True) if self.seen.count(tuple(np.round(x, 12))) == 1 and i % 2 == 0 else o
                    for i, (x, o) in enumerate(zip(xs, out))]

    obj = Flaky(dim=3)
    r = make(tmp_path, objective=obj, batch=2)
    r.run()
    trials = assert_exact(r)
    stale = [t for t in trials if t.state == TrialState.FAIL and t.user_attrs.get("interrupted")]
    assert stale and not any("error" in t.user_attrs for t in stale)
    retried = {tuple(sorted(t.params.items())) for t in r.trials()}
    assert all(tuple(sorted(t.params.items())) in retried for t in stale)
    for t in stale:  # the retry carries the same stage, slot and (CMA-ES) generation and index
        twin = next(c for c in r.counted(t.user_attrs["stage"]) if c.params == t.params)
        assert {k: twin.user_attrs.get(k) for k in ("stage", "slot", "generation", "index")} == \
               {k: t.user_attrs.get(k) for k in ("stage", "slot", "generation", "index")}


def test_a_design_interrupted_every_time_ends_as_one_counted_failure(tmp_path):
    class Never(Counting):
        def evaluate(self, xs, names=None):
            super().evaluate(xs)
            return [Outcome(None, interrupted=True) for _ in xs]

    r = make(tmp_path, objective=Never(dim=3), stages=[{"name": "sobol", "kind": "sobol", "budget": 2}])
    r.run()
    failed = r.counted("sobol")
    assert len(failed) == 2 and all("interrupted 5 times" in t.user_attrs["error"] for t in failed)
    assert {s.trial_id for s in r.ledger.slots("sobol").values()} == {t._trial_id for t in failed}  # each slot points at its FAIL


def test_a_design_that_keeps_a_checkpoint_each_time_is_never_given_up(tmp_path):
    """Preempted more often than MAX_INTERRUPTIONS, but each attempt keeps a checkpoint (progress): the slot goes on
    until its evaluation finishes; an attempt that keeps nothing counts toward giving up again."""
    from hexdesign.optimize.study import MAX_INTERRUPTIONS

    class Preempted(Counting):
        attempts = 0

        def evaluate(self, xs, names=None, on_saved=None):
            self.attempts += 1
            if self.attempts <= 2 * MAX_INTERRUPTIONS:
                on_saved(self.attempts)  # one more halving boundary reached and kept, then the job is preempted
                return [Outcome(None, interrupted=True) for _ in xs]
            return super().evaluate(xs)

    obj = Preempted(dim=3)
    r = make(tmp_path, objective=obj, stages=[{"name": "sobol", "kind": "sobol", "budget": 1}])
    r.run()
    (t,) = r.counted("sobol")
    assert t.state == TrialState.COMPLETE and obj.attempts == 2 * MAX_INTERRUPTIONS + 1


def test_a_design_that_keeps_the_same_boundary_each_time_is_given_up(tmp_path):
    """Each attempt starts over and is preempted after keeping its first boundary (the batch's partners changed, so the
    checkpoint did not match): no attempt gets further than the first, so the slot ends FAIL after MAX_INTERRUPTIONS."""
    from hexdesign.optimize.study import MAX_INTERRUPTIONS

    class StartsOver(Counting):
        attempts = 0

        def evaluate(self, xs, names=None, on_saved=None):
            self.attempts += 1
            on_saved(1)
            return [Outcome(None, interrupted=True) for _ in xs]

    obj = StartsOver(dim=3)
    r = make(tmp_path, objective=obj, stages=[{"name": "sobol", "kind": "sobol", "budget": 1}])
    r.run()
    (t,) = r.counted("sobol")
    assert t.state == TrialState.FAIL and "interrupted 5 times" in t.user_attrs["error"]
    assert obj.attempts == MAX_INTERRUPTIONS  # (before: each attempt's boundary 1 reset the count, and it never ended)


class InterruptsSome(Counting):
    """Every third design's first evaluation is cut off (a cancelled job): retried, never counted."""

    def evaluate(self, xs, names=None):
        out = super().evaluate(xs)
        return [Outcome(None, interrupted=True) if self.seen.count(tuple(np.round(x, 12))) == 1 and int(x[1] * 1e6) % 3 == 0 else o
                for x, o in zip(xs, out)]


@pytest.mark.parametrize("backend,batch", [("sqlite", 1), ("sqlite", 2), ("postgresql", 1)])
def test_several_workers_stop_exactly_at_the_budgets_without_duplicates(tmp_path, request, backend, batch):
    storage = request.getfixturevalue("fresh_database") if backend == "postgresql" else None
    stages = [{"name": "sobol", "kind": "sobol", "budget": 10}, {"name": "rand", "kind": "random", "budget": 9},
              {"name": "cmaes", "kind": "cmaes", "budget": 10, "popsize": 4, "sigma0": 0.2}]
    obj = InterruptsSome(dim=3)
    runners = [make(tmp_path, storage, objective=obj, batch=batch, stages=stages) for _ in range(4)]
    errors = []

    def work(r):
        try:
            r.run()
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(r,)) for r in runners]
    [t.start() for t in threads]
    [t.join(300) for t in threads]
    assert not errors
    trials = assert_exact(runners[0], {s["name"]: s["budget"] for s in stages})
    stale = [t for t in trials if t.user_attrs.get("interrupted")]
    assert stale and len(obj.seen) == 29 + len(stale) and len(set(obj.seen)) == 29  # once each, plus the retries


def test_a_resumed_study_keeps_its_stage_budgets_exact(tmp_path, monkeypatch):
    for nth in (3, 8):  # two deaths, then a resume
        kill_at(monkeypatch, "evaluate", nth)
        with pytest.raises(Killed):
            make(tmp_path).run()
    monkeypatch.setattr(study_mod, "pause_point", lambda p: None)
    r = make(tmp_path)
    r.run()
    assert_exact(r)
    r.run()  # a finished study run again evaluates nothing
    assert_exact(r)


@pytest.mark.parametrize("url", ["sqlite:///:memory:", "journal.log", "foo://x"])
def test_storages_without_the_ledger_are_refused(tmp_path, url):
    with pytest.raises(ConfigError, match="optimizer.storage"):
        make(tmp_path, storage=url)


def test_a_study_written_without_the_ledger_is_refused(tmp_path):
    study = optuna.create_study(study_name="s", storage=f"sqlite:///{tmp_path}/o.db", direction="maximize")
    t = study.ask({"x00": optuna.distributions.FloatDistribution(0, 1)})
    t.set_user_attr("stage", "sobol")
    study.tell(t, 1.0)
    with pytest.raises(ConfigError, match="without the budget ledger"):
        make(tmp_path).run()


@pytest.mark.parametrize("kind,feasible_only", [("random", False), ("tpe", True)])
def test_two_workers_whose_sampler_proposes_the_same_point_keep_it_once(tmp_path, monkeypatch, kind, feasible_only):
    """Two GPs that found the same acquisition maximum: the second draw of the point is dropped and redrawn."""
    stages = [{"name": "rand", "kind": kind, "budget": 6}]
    fixed = iter([[0.25, 0.5, 0.75]] * 2)
    orig = StudyRunner._suggest

    def suggest(self, trial_id, sampler):  # the first two suggestions of the study are the same point
        xi = next(fixed, None)
        if xi is None:
            return orig(self, trial_id, sampler)
        for n, v in zip(self.names, xi):
            self.storage.set_trial_param(trial_id, n, v, self.dists[n])
        return xi

    monkeypatch.setattr(StudyRunner, "_suggest", suggest)
    r = make(tmp_path, stages=stages, batch=2, feasible_only=feasible_only)
    r.run()
    trials = assert_exact(r, {"rand": 6})
    dropped = [t for t in trials if t.user_attrs.get("duplicate")]
    assert len(dropped) == 1 and dropped[0].state == TrialState.FAIL and dropped[0].params == {"x00": 0.25, "x01": 0.5, "x02": 0.75}
