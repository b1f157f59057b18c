"""Multi-fidelity across designs: an optuna pruner stops designs at the evaluation's halving boundaries.
A pruned design is PRUNED in the storage with the value the pruner saw; batched evaluation takes the
decisions one design at a time takes; a study killed anywhere (inside a rung report too) and resumed
takes the decisions of an uninterrupted one; GPU-epoch budgets stop a stage."""

import numpy as np
import pytest
from optuna.trial import TrialState

import hexdesign.optimize.study as study_mod
from hexdesign.errors import ConfigError
from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.objective import FidelityAnalytic
from hexdesign.optimize.study import StudyRunner
from tests.test_study_lifecycle import Killed, kill_at


class Seen(FidelityAnalytic):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.seen = []

    def evaluate(self, xs, names=None, rungs=None):
        self.seen += [tuple(np.round(x, 12)) for x in xs]
        return super().evaluate(xs, names, rungs)


def objective():
    return Seen(dim=3, epochs=(100, 100, 200), seeds=2, noise=0.5, bias=2.0, infeasible_below=0.3)


def stages(pruner="successive_halving", budget=14, budget_epochs=0, kind="random"):
    return [{"name": "s", "kind": kind, "budget": budget, "pruner": pruner, "reduction_factor": 2, "budget_epochs": budget_epochs}]


def make(path, batch=1, st=None, obj=None):
    cfg = OptimizerConfig(stages=[StageConfig(**s) for s in (st or stages())], storage=f"sqlite:///{path}/o.db", study_name="mf",
                          batch_size=batch)
    return StudyRunner(obj or objective(), cfg, 3, heartbeat_s=1)


def decisions(r):
    """Per slot: its design, final state, value and the rung values the pruner recorded."""
    out = {}
    for t in r.counted("s"):
        rungs = {k: v for k, v in t.system_attrs.items() if k.startswith("completed_rung_")}
        out[t.user_attrs["slot"]] = (tuple(t.params.values()), t.state, t.value, dict(t.intermediate_values), rungs)
    return out


def test_a_pruned_design_is_pruned_in_the_storage_with_the_value_the_pruner_saw(tmp_path):
    obj = objective()
    r = make(tmp_path, obj=obj)
    r.run()
    counted = r.counted("s")
    pruned = [t for t in counted if t.state == TrialState.PRUNED]
    complete = [t for t in counted if t.state == TrialState.COMPLETE]
    assert len(counted) == 14 and pruned and complete
    for t in pruned:
        step = max(t.intermediate_values)
        assert step in obj.rung_steps() and t.value == t.intermediate_values[step]
        assert t.system_attrs[f"completed_rung_{obj.rung_steps().index(step)}"] == t.value  # what the pruner compared
        assert t.value == obj.value_at(np.array(list(t.params.values())), step)
    for t in complete:  # went on through every boundary and was measured at full fidelity
        assert sorted(t.intermediate_values) == obj.rung_steps()
    assert r.best().state == TrialState.COMPLETE
    report = r.search_report()
    assert report["n_pruned"] == {"s": len(pruned)}
    per_trial = {t.number: 2 * (max(t.intermediate_values) if t.state == TrialState.PRUNED else 400) for t in counted}
    assert report["run_epochs"] == {"s": sum(per_trial.values())}


@pytest.mark.parametrize("pruner", ["successive_halving", "hyperband"])
def test_batched_multi_fidelity_takes_the_decisions_of_one_design_at_a_time(tmp_path, pruner):
    runs = {}
    for batch in (1, 4, 5):
        (tmp_path / str(batch)).mkdir()
        r = make(tmp_path / str(batch), batch=batch, st=stages(pruner))
        r.run()
        runs[batch] = decisions(r)
    assert runs[1] == runs[4] == runs[5]
    assert any(d[1] == TrialState.PRUNED for d in runs[1].values())


@pytest.mark.parametrize("phase,nth,kind,pruner", [
    ("rung", 7, "random", "successive_halving"), ("rung", 12, "random", "successive_halving"),
    ("evaluate", 6, "random", "successive_halving"), ("telling", 9, "random", "successive_halving"),
    ("told", 4, "random", "successive_halving"), ("rung", 12, "gp", "successive_halving"), ("told", 9, "gp", "successive_halving"),
    ("evaluate", 2, "random", "hyperband"), ("rung", 5, "random", "hyperband"), ("evaluate", 7, "random", "hyperband")])
def test_a_resumed_study_resumes_its_rungs(tmp_path, monkeypatch, phase, nth, kind, pruner):
    """Killed anywhere and resumed, a study takes an uninterrupted one's decisions; with the gp stage too, whose
    model reads the pruned designs (a resumed GP must see the same pruned values as the uninterrupted one); with
    Hyperband too, whose brackets must not move with the trial numbers a kill shifts (a retry is a new trial)."""
    st = stages(pruner=pruner, kind=kind) if kind == "random" else [{**stages(pruner=pruner, kind=kind)[0], "n_startup": 5}]
    (tmp_path / "whole").mkdir()
    whole = make(tmp_path / "whole", st=st)
    whole.run()
    kill_at(monkeypatch, phase, nth)
    obj = objective()
    with pytest.raises(Killed):
        make(tmp_path, obj=obj, st=st).run()
    monkeypatch.setattr(study_mod, "pause_point", lambda p: None)
    r = make(tmp_path, obj=obj, st=st)
    r.run()
    assert decisions(r) == decisions(whole)
    assert any(d[1] == TrialState.PRUNED for d in decisions(whole).values())  # rungs really decided something
    assert not [t for t in r.study.get_trials(deepcopy=False) if t.state == TrialState.RUNNING]


def test_a_gpu_epoch_budget_stops_the_stage(tmp_path):
    r = make(tmp_path, st=stages(budget=50, budget_epochs=2000))
    r.run()
    slots = r.ledger.slots("s")
    spent = r.search_report()["run_epochs"]["s"]
    assert spent >= 2000 and len(r.counted("s")) < 50
    # no design started once the finished ones had trained the budget: without the last, it was short
    last = max(r.counted("s"), key=lambda t: t.number)
    assert spent - study_mod.run_epochs(slots[last.user_attrs["slot"]]) < 2000


def test_pruned_designs_reach_the_samplers_as_pruned(tmp_path):
    st = [{"name": "s", "kind": "tpe", "budget": 10, "n_startup": 4, "pruner": "successive_halving"}]
    r = make(tmp_path, st=st)
    r.run()
    assert len(r.counted("s")) == 10 and r.trials("s", (TrialState.PRUNED,))


def test_boundaries_that_are_not_the_pruners_rungs_are_refused(tmp_path, caplog):
    with pytest.raises(ConfigError) as e:
        make(tmp_path, st=[{**stages()[0], "reduction_factor": 3}])
    assert e.value.field == "optimizer.stages[0].reduction_factor"
    r = make(tmp_path, obj=Seen(dim=3, epochs=(400,)))  # no boundary to prune at: whole designs, and it says so
    assert "stops no design" in caplog.text
    r.run()
    assert {t.state for t in r.counted("s")} == {TrialState.COMPLETE}
    with pytest.raises(ConfigError, match="must be one of"):
        make(tmp_path, st=[{**stages()[0], "pruner": "median"}])


@pytest.mark.parametrize("pruned_in_model", [True, False])
def test_the_gp_stage_fits_pruned_designs_at_the_value_their_pruner_saw(tmp_path, monkeypatch, pruned_in_model):
    """optuna's GPSampler fits COMPLETE trials only; the gp stage (pruned_in_model, the default) also gives it each
    pruned design at its last rung value, so it does not propose a pruned region again. The storage keeps them
    PRUNED. Checked on what the GP is fitted on, at each of its suggestions in a real study."""
    import optuna

    fitted = []
    real = optuna.samplers.GPSampler._sample_relative_impl

    def spy(self, study, completed, running, space):
        fitted.append(sorted((t.number, t.value) for t in completed))
        return real(self, study, completed, running, space)

    monkeypatch.setattr(optuna.samplers.GPSampler, "_sample_relative_impl", spy)
    st = [{"name": "s", "kind": "gp", "budget": 12, "n_startup": 6, "pruner": "successive_halving", "pruned_in_model": pruned_in_model}]
    r = make(tmp_path, st=st)
    r.run()
    pruned = r.trials("s", (TrialState.PRUNED,))
    assert len(r.counted("s")) == 12 and pruned and fitted
    last = fitted[-1]  # the last suggestion saw every trial finished before it
    before_last = [t for t in r.counted("s") if t.number < max(n for n, _ in last) + 1]
    seen = dict(last)
    for t in before_last:
        if t.state == TrialState.PRUNED and pruned_in_model:
            assert seen[t.number] == t.intermediate_values[max(t.intermediate_values)]
        elif t.state == TrialState.PRUNED:
            assert t.number not in seen
    assert any(t.number in seen for t in before_last if t.state == TrialState.PRUNED) == pruned_in_model
    assert all(t.state == TrialState.PRUNED for t in pruned)  # read as complete, stored as pruned


def test_a_broken_design_of_a_fidelity_batch_fails_alone():
    """objective=fidelity honours raise_above and nan_above as the analytic objective does: that design's outcome is a
    failure with its reason, its batch partners are trained and scored."""
    obj = FidelityAnalytic(dim=3, raise_above=0.9, nan_above=0.8)
    ok, nan, crash = obj.evaluate([[0.5, 0.5, 0.5], [0.85, 0.5, 0.5], [0.95, 0.5, 0.5]])
    assert ok.value == obj.value_at([0.5, 0.5, 0.5], obj.final_step()) and ok.error is None
    assert nan.value is None and "non-finite" in nan.error
    assert crash.value is None and "simulated crash" in crash.error
