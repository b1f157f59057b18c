"""optimizer.feasible_only: every stage proposes only designs that pass the hover check; rejected draws
are recorded but never evaluated, counted in a budget or taken as the best; feasible_only=false keeps
the old behaviour; impossible settings are refused naming the field."""

import threading

import numpy as np
import pytest
from optuna.trial import TrialState

from hexdesign.errors import ConfigError
from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.objective import AnalyticObjective
from hexdesign.optimize.study import CONSTRAINT, StudyRunner, sobol_point

HALF = 0.5  # designs with xi[0] below this cannot 'hover': half the space


class Seen(AnalyticObjective):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.seen = []

    def evaluate(self, xs, names=None):
        self.seen += [np.asarray(x, float) for x in xs]
        return super().evaluate(xs)


def make(tmp_path, stages, feasible_only=True, batch=1, objective=None, name="s", max_rejections=1000):
    cfg = OptimizerConfig(stages=[StageConfig(**s) for s in stages], storage=f"sqlite:///{tmp_path}/o.db", study_name=name,
                          batch_size=batch, feasible_only=feasible_only, max_rejections=max_rejections)
    return StudyRunner(objective or Seen(dim=3, infeasible_below=HALF), cfg, 3, heartbeat_s=1)


ALL_KINDS = [{"name": "sobol", "kind": "sobol", "budget": 6}, {"name": "rand", "kind": "random", "budget": 5},
             {"name": "tpe", "kind": "tpe", "budget": 5, "n_startup": 2}, {"name": "gp", "kind": "gp", "budget": 5, "n_startup": 2},
             {"name": "cmaes", "kind": "cmaes", "budget": 6, "popsize": 3, "sigma0": 0.4}]


def rejected_on_slots(r, stage):
    return sum((s.design or {}).get("rejected_before", 0) for s in r.ledger.slots(stage).values())


@pytest.mark.parametrize("batch", [1, 2])
def test_no_infeasible_design_is_evaluated_or_counted(tmp_path, batch):
    obj = Seen(dim=3, infeasible_below=HALF)
    r = make(tmp_path, ALL_KINDS, objective=obj, batch=batch)
    r.run()
    assert obj.seen and all(x[0] >= HALF for x in obj.seen)  # nothing that cannot hover was ever trained
    for s in ALL_KINDS:
        counted = r.counted(s["name"])
        assert len(counted) == s["budget"]  # rejected draws take no budget
        assert all(t.params["x00"] >= HALF and t.user_attrs["feasible"] for t in counted)
    assert r.best().params["x00"] >= HALF
    assert sum(rejected_on_slots(r, s["name"]) for s in ALL_KINDS) > 5  # the rejections happened, and are on record
    all_trials = r.study.get_trials(deepcopy=False)
    rejected = [t for t in all_trials if t.user_attrs.get("rejected")]
    assert rejected and all(t.state == TrialState.COMPLETE and t.system_attrs[CONSTRAINT] == 1.0 and t.params["x00"] < HALF
                            for t in rejected)  # GP and TPE were told the infeasible points as constraint violations
    assert all(t.system_attrs.get(CONSTRAINT) == 0.0 for t in all_trials if t.state == TrialState.COMPLETE and not t.user_attrs.get("rejected"))
    assert not {t.number for t in rejected} & {t.number for t in r.trials()}
    report = r.search_report()
    assert report["n_rejected"] == {s["name"]: rejected_on_slots(r, s["name"]) for s in ALL_KINDS}


def test_feasible_only_false_keeps_the_old_behaviour(tmp_path):
    stages = [{"name": "sobol", "kind": "sobol", "budget": 8}]
    obj = Seen(dim=3, infeasible_below=HALF)
    r = make(tmp_path, stages, feasible_only=False, objective=obj)
    r.run()
    counted = r.counted("sobol")
    assert [[t.params[n] for n in r.names] for t in counted] == [sobol_point(3, 0, k) for k in range(8)]  # slot k is point k
    assert any(x[0] < HALF for x in obj.seen) and any(not t.user_attrs["feasible"] for t in counted)
    assert not [t for t in r.study.get_trials(deepcopy=False) if CONSTRAINT in t.system_attrs]


def test_feasible_sobol_points_are_the_sequence_without_the_infeasible_ones(tmp_path):
    r = make(tmp_path, [{"name": "sobol", "kind": "sobol", "budget": 6}])
    r.run()
    feasible = [p for p in (sobol_point(3, 0, k) for k in range(64)) if p[0] >= HALF][:6]
    assert [[t.params[n] for n in r.names] for t in r.counted("sobol")] == feasible


def killed_then_resumed(tmp_path, monkeypatch, stages, phase: str, nth: int):
    """The study killed at the nth arrival at `phase`, then run to its end by a new worker (returned)."""
    import hexdesign.optimize.study as study_mod
    from tests.test_study_lifecycle import Killed, kill_at

    kill_at(monkeypatch, phase, nth)
    with pytest.raises(Killed):
        make(tmp_path, stages).run()
    monkeypatch.setattr(study_mod, "pause_point", lambda p: None)
    r = make(tmp_path, stages)
    r.run()
    return r


@pytest.mark.parametrize("nth", [1, 2, 3, 5])
def test_a_worker_killed_after_drawing_a_sobol_point_loses_no_point(tmp_path, monkeypatch, nth):
    """Killed between drawing its slot's point and storing it (`ask`), a retry draws the same point: the study
    evaluates the feasible sequence an uninterrupted one evaluates, no index burned."""
    stages = [{"name": "sobol", "kind": "sobol", "budget": 6}]
    r = killed_then_resumed(tmp_path, monkeypatch, stages, "ask", nth)
    ks = [k for k in range(64) if sobol_point(3, 0, k)[0] >= HALF][:6]
    assert [[t.params[n] for n in r.names] for t in r.counted("sobol")] == [sobol_point(3, 0, k) for k in ks]
    assert rejected_on_slots(r, "sobol") == ks[-1] + 1 - 6  # every infeasible index before them, each counted once


@pytest.mark.parametrize("kind,nth", [("tpe", 1), ("tpe", 3), ("gp", 1)])
def test_a_worker_killed_while_telling_a_rejection_leaves_no_trial_running(tmp_path, monkeypatch, kind, nth):
    """Killed between tagging a suggestion rejected and completing it (`reject`), the trial is RUNNING and rejected:
    the resumed study ends it FAIL `interrupted` like any trial of a dead worker, and fills its budget exactly."""
    stages = [{"name": "s", "kind": kind, "budget": 5, "n_startup": 0 if kind == "tpe" else 2}]
    r = killed_then_resumed(tmp_path, monkeypatch, stages, "reject", nth)
    trials = r.study.get_trials(deepcopy=False)
    assert not [t.number for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    assert [t.state for t in trials if t.user_attrs.get("rejected") and t.user_attrs.get("interrupted")] == [TrialState.FAIL]
    assert len(r.counted("s")) == 5 and all(t.params["x00"] >= HALF for t in r.counted("s"))


def test_concurrent_workers_never_draw_one_sobol_index_twice(tmp_path):
    stages = [{"name": "sobol", "kind": "sobol", "budget": 16}]
    obj = Seen(dim=3, infeasible_below=HALF)
    runners = [make(tmp_path, stages, objective=obj) for _ in range(4)]
    threads = [threading.Thread(target=r.run) for r in runners]
    [t.start() for t in threads]
    [t.join(120) for t in threads]
    slots = runners[0].ledger.slots("sobol")
    indices = [s.design["sobol_index"] for s in slots.values()]
    assert len(slots) == 16 and len(set(indices)) == 16
    assert len(runners[0].counted("sobol")) == 16 and len(obj.seen) == 16


def test_cmaes_resampling_is_deterministic_and_replayed(tmp_path):
    stages = [{"name": "cmaes", "kind": "cmaes", "budget": 12, "popsize": 4, "sigma0": 0.4}]

    def designs(sub):
        (tmp_path / sub).mkdir()
        r = make(tmp_path / sub, stages)
        r.run()
        return r, [[t.params[n] for n in r.names] for t in r.counted("cmaes")]

    r, a = designs("a")
    _, b = designs("b")
    assert a == b and all(x[0] >= HALF for x in a)
    assert rejected_on_slots(r, "cmaes") > 0
    gens = [r.ledger.read_once(f"cmaes_gen:cmaes:{g}") for g in range(3)]
    assert all(sum(g["rejected"]) == g["redrawn"] for g in gens)


def test_a_design_space_that_cannot_hover_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ConfigError, match="cannot hover") as e:
        make(tmp_path, [{"name": "sobol", "kind": "sobol", "budget": 3}], objective=Seen(dim=3, infeasible_below=2.0))
    assert e.value.field == "optimizer.feasible_only"
    assert not (tmp_path / "o.db").exists()


@pytest.mark.parametrize("kind", ["sobol", "random", "gp", "cmaes"])
def test_a_stage_whose_bounded_tries_find_nothing_stops_naming_the_field(tmp_path, kind):
    r = make(tmp_path, [{"name": "s", "kind": kind, "budget": 3, "popsize": 2}], max_rejections=20)
    r.feasible_design = lambda xi: False
    with pytest.raises(ConfigError, match="drew 20 designs") as e:
        r.run()
    assert e.value.field == "optimizer.max_rejections"


def test_an_objective_without_a_hover_check_needs_feasible_only_off(tmp_path):
    class NoCheck:
        def evaluate(self, xs, names=None):
            return AnalyticObjective(dim=3).evaluate(xs)

    with pytest.raises(ConfigError, match="no hover check") as e:
        make(tmp_path, [{"name": "sobol", "kind": "sobol", "budget": 2}], objective=NoCheck())
    assert e.value.field == "optimizer.feasible_only"
    make(tmp_path, [{"name": "sobol", "kind": "sobol", "budget": 2}], objective=NoCheck(), feasible_only=False).run()


def test_a_study_keeps_the_setting_it_was_started_with(tmp_path, caplog):
    stages = [{"name": "sobol", "kind": "sobol", "budget": 3}]
    make(tmp_path, stages, feasible_only=False).run()
    r = make(tmp_path, stages + [{"name": "gp", "kind": "gp", "budget": 2}])
    assert not r.feasible_only and "started with optimizer.feasible_only=false" in caplog.text
    r.run()
    assert len(r.counted("gp")) == 2


def test_the_app_refuses_a_space_that_cannot_hover_in_one_line(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": f"{root}:{root / 'plugins'}", "OMP_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.optimize", "experiment=analytic", "tracking=none",
                        "objective.infeasible_below=2.0", "optimizer.max_rejections=50", f"optimizer.storage=sqlite:///{tmp_path}/s.db",
                        f"hydra.run.dir={tmp_path}/run"], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and r.stderr.startswith("error: optimizer.feasible_only: none of 50")
    assert not (tmp_path / "s.db").exists()


class BreaksAbove(Seen):
    """A plugin encoding whose layout() raises in part of the space: its hover check raises there too."""

    def feasible_design(self, xi) -> bool:
        if xi[0] > 0.6:
            raise ValueError("the lab's decoding cannot place motors here")
        return super().feasible_design(xi)


def test_a_design_that_fails_to_build_is_no_reason_to_refuse_the_study(tmp_path):
    """The start-up probe (can anything hover?) raised on its first random point, so a study over an encoding whose
    layout() breaks somewhere was refused whole, not one failed evaluation per such proposal as README says."""
    r = make(tmp_path, [{"name": "sobol", "kind": "sobol", "budget": 4}], objective=BreaksAbove(dim=3, infeasible_below=0.2))
    r.run()
    assert len(r.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))) >= 4


def test_a_study_goes_on_with_its_stages_and_may_add_more_but_not_others(tmp_path):
    """`experiment=analytic optimizer=tpe` after `experiment=analytic` put a TPE stage at index 0 of the same study:
    its Sobol start drew the old Sobol stage's points and the study stopped with a traceback (a newcomer's audit)."""
    sobol = {"name": "sobol", "kind": "sobol", "budget": 3}
    make(tmp_path, [sobol]).run()
    with pytest.raises(ConfigError) as e:
        make(tmp_path, [{"name": "tpe", "kind": "tpe", "budget": 3, "n_startup": 2}])
    assert e.value.field == "optimizer.stages" and "started with the stages sobol (sobol); this run has tpe (tpe)" in str(e.value)
    with pytest.raises(ConfigError):
        make(tmp_path, [{**sobol, "kind": "random"}])  # the same name, another kind
    grown = make(tmp_path, [{**sobol, "budget": 4}, {"name": "rand", "kind": "random", "budget": 2}])  # a budget, a stage after
    grown.run()
    assert len(grown.feasible()) == 6
    with pytest.raises(ConfigError) as e:  # the added stage keeps its kind (a later run made it TPE: one budget, two samplers)
        make(tmp_path, [sobol, {"name": "rand", "kind": "tpe", "budget": 2}])
    assert e.value.field == "optimizer.stages[1]" and "stage 'rand' was added to study 's' as random at stages[1]" in str(e.value)
    make(tmp_path, [sobol, {"name": "rand", "kind": "random", "budget": 3}])  # as it was added: fine
