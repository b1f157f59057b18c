"""Converting a study from before the budget ledger (hexdesign.optimize.migrate): the copy keeps every trial
(number, params, value, tags), closes the interrupted ones, gives each counted trial its slot, and the engine
resumes it to its budget exactly, with feasible_only, evaluating no legacy design again; bad input is refused
without writing anything; the committed headline study converts and resumes with a GP-drawn design."""

import shutil
from pathlib import Path

import numpy as np
import optuna
import pytest
from optuna.distributions import FloatDistribution
from optuna.trial import TrialState, create_trial

from hexdesign.errors import ConfigError
from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.migrate import main, migrate_legacy_study, run_epochs_of
from hexdesign.optimize.objective import AnalyticObjective
from hexdesign.optimize.study import CONSTRAINT, StudyRunner, sobol_point

ROOT = Path(__file__).resolve().parents[1]
DIST = {f"x{i:02d}": FloatDistribution(0.0, 1.0) for i in range(3)}
SETTINGS = {"evaluation.seeds": "4", "evaluation.epochs": "[10, 20]", "evaluation.keep": "[2, 1]"}


class Seen(AnalyticObjective):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.seen = []

    def evaluate(self, xs, names=None):
        self.seen += [tuple(float(v) for v in x) for x in xs]
        return super().evaluate(xs)


def legacy_study(path: Path) -> optuna.Study:
    """What the engine before the ledger left: 6 evaluations of stage 'bo' (Sobol points, 2 cannot hover: 0),
    a FAIL of an interrupted batch and a RUNNING trial of a killed run; no slots, no constraints, no ledger."""
    st = optuna.create_study(study_name="legacy", storage=f"sqlite:///{path}", direction="maximize")
    st.set_user_attr("objective_settings", SETTINGS)
    obj = AnalyticObjective(dim=3, infeasible_below=0.5)
    for k in range(6):
        xi = sobol_point(3, 0, k)
        o = obj.evaluate([xi])[0]
        st.add_trial(create_trial(params=dict(zip(DIST, xi)), distributions=DIST, value=o.value,
                                  user_attrs={"stage": "bo", "sampler": "QMCSampler", "feasible": o.feasible}))
        if k == 3:
            st.add_trial(create_trial(state=TrialState.FAIL, params=dict(zip(DIST, sobol_point(3, 0, 9))), distributions=DIST,
                                      user_attrs={"stage": "bo", "sampler": "QMCSampler"}))
    tid = st._storage.create_new_trial(st._study_id)
    st._storage.set_trial_user_attr(tid, "stage", "bo")
    return st


def test_the_copy_keeps_every_trial_and_gives_each_counted_one_its_slot(tmp_path):
    old = legacy_study(tmp_path / "old.db")
    before = [(t.number, t.state, t.params, t.value) for t in old.get_trials()]
    done = migrate_legacy_study(f"sqlite:///{tmp_path}/old.db", "legacy", f"sqlite:///{tmp_path}/new.db", wall_s=12.5, device="GPU X")
    assert done["slots"] == {"bo": 6} and done["interrupted"] == 1 and done["trials"] == 8
    new = optuna.load_study(study_name="legacy", storage=f"sqlite:///{tmp_path}/new.db")
    ts = new.get_trials()
    assert [(t.number, t.params, t.value) for t in ts] == [(n, p, v) for n, _, p, v in before]
    assert [t.state for t in ts][:-1] == [s for _, s, _, _ in before][:-1] and ts[-1].state == TrialState.FAIL
    assert ts[-1].user_attrs["interrupted"] is True
    counted = [t for t in ts if t.state == TrialState.COMPLETE]
    assert [t.user_attrs["slot"] for t in counted] == list(range(6))
    assert all(t.system_attrs[CONSTRAINT] == (0.0 if t.user_attrs["feasible"] else 1.0) for t in counted)
    assert {t.user_attrs["run_epochs"] for t in counted if t.user_attrs["feasible"]} == {4 * 10 + 2 * 20}
    assert new.user_attrs["objective_settings"] == SETTINGS and new.user_attrs["run_time:legacy"]["wall_s"] == 12.5
    assert (tmp_path / "old.db").exists() and not list(tmp_path.glob(".new.db*"))


def test_the_engine_resumes_the_copy_to_its_budget_and_evaluates_no_legacy_design_again(tmp_path):
    legacy_study(tmp_path / "old.db")
    migrate_legacy_study(f"sqlite:///{tmp_path}/old.db", "legacy", f"sqlite:///{tmp_path}/new.db")
    cfg = OptimizerConfig(stages=[StageConfig(name="bo", kind="gp", budget=10, n_startup=4)], storage=f"sqlite:///{tmp_path}/new.db",
                          study_name="legacy", batch_size=2, feasible_only=True)
    obj = Seen(dim=3, infeasible_below=0.5)
    r = StudyRunner(obj, cfg, 3, heartbeat_s=1)
    assert r.feasible_only
    r.run()
    assert len(r.counted("bo")) == 10 and len(obj.seen) == 4  # 6 on record, 4 new: the budget exactly
    legacy = {tuple(sobol_point(3, 0, k)) for k in range(6)}
    assert not legacy & set(obj.seen) and all(x[0] >= 0.5 for x in obj.seen)  # new ones feasible, none again
    assert [t.user_attrs["slot"] for t in r.counted("bo")] == list(range(10))
    feasible_legacy = sum(sobol_point(3, 0, k)[0] >= 0.5 for k in range(6))
    assert 0 < feasible_legacy < 6  # both kinds on record
    assert r.search_report()["run_epochs"] == {"bo": 80 * feasible_legacy}  # the legacy GPU-epochs count in the cost


def test_refusals_write_nothing(tmp_path):
    legacy_study(tmp_path / "old.db")
    src = f"sqlite:///{tmp_path}/old.db"
    with pytest.raises(ConfigError, match="no study 'nope'"):
        migrate_legacy_study(src, "nope", f"sqlite:///{tmp_path}/a.db")
    (tmp_path / "taken.db").write_bytes(b"")
    with pytest.raises(ConfigError, match="exists"):
        migrate_legacy_study(src, "legacy", f"sqlite:///{tmp_path}/taken.db")
    migrate_legacy_study(src, "legacy", f"sqlite:///{tmp_path}/new.db")
    with pytest.raises(ConfigError, match="already has budget slots"):
        migrate_legacy_study(f"sqlite:///{tmp_path}/new.db", "legacy", f"sqlite:///{tmp_path}/b.db")
    cma = optuna.load_study(study_name="legacy", storage=src)
    cma.add_trial(create_trial(params=dict(zip(DIST, [0.6, 0.5, 0.5])), distributions=DIST, value=1.0,
                               user_attrs={"stage": "cmaes", "generation": 0, "index": 0}))
    with pytest.raises(ConfigError, match="CMA-ES trials"):
        migrate_legacy_study(src, "legacy", f"sqlite:///{tmp_path}/d.db")
    assert not any((tmp_path / f"{n}.db").exists() for n in "abd") and (tmp_path / "taken.db").read_bytes() == b""
    assert main(["--storage", src, "--study", "nope", "--to", f"sqlite:///{tmp_path}/c.db"]) == 2 and not (tmp_path / "c.db").exists()


def test_a_conversion_that_fails_midway_leaves_no_target(tmp_path, monkeypatch):
    from hexdesign.optimize import ledger

    legacy_study(tmp_path / "old.db")
    monkeypatch.setattr(ledger.Ledger, "add_done", lambda *a, **k: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        migrate_legacy_study(f"sqlite:///{tmp_path}/old.db", "legacy", f"sqlite:///{tmp_path}/new.db")
    assert list(tmp_path.iterdir()) == [tmp_path / "old.db"]


@pytest.mark.parametrize("settings,epochs", [(SETTINGS, 80), ({"evaluation.seeds": "4", "evaluation.epochs": "[1200]",
                                                               "evaluation.keep": "[1]"}, 4800), ({}, None)])
def test_run_epochs_of_a_protocol(settings, epochs):
    assert run_epochs_of(settings) == epochs


@pytest.mark.parametrize("source", ["legacy", "committed"])
def test_the_headline_study_converts_and_resumes_with_a_gp_design(tmp_path, source):
    """The headline study as it was before the ledger (tests/data/paper_task_b_legacy.db), converted, and as committed
    after its conversion (docs/results/study/paper_task_b.db, what the GPU visits carry): the engine opens it under the
    headline command's settings with 64 evaluations on record and draws slot 64 of 'bo' from the GP, a design that hovers."""
    from hexdesign.optimize.objectives import make_objective
    from tests.conftest import compose_obj

    if source == "legacy":
        migrate_legacy_study(f"sqlite:///{ROOT}/tests/data/paper_task_b_legacy.db", "paper_task_b", f"sqlite:///{tmp_path}/study.db")
    else:
        shutil.copy(ROOT / "docs" / "results" / "study" / "paper_task_b.db", tmp_path / "study.db")
    cfg = compose_obj("optimize", ["experiment=paper_task_b", "evaluation=quick", "tracking=none", "optimizer.batch_size=1",
                                   "optimizer.feasible_only=true", f"optimizer.storage=sqlite:///{tmp_path}/study.db"])
    objective = make_objective(cfg, tmp_path / "run")
    r = StudyRunner(objective, cfg.optimizer, cfg.design.dim, heartbeat_s=20)
    r._check_not_legacy()
    assert r._recover()["done"] == 64 and r.feasible_only
    jobs = r._claim()
    assert [(j.stage.name, j.slot.slot) for j in jobs] == [("bo", 64)]
    drawn = next(t for t in r.study.get_trials(deepcopy=False) if t._trial_id == jobs[0].trial_id)
    assert drawn.user_attrs["sampler"].endswith("GPSampler") and objective.feasible_design(np.asarray(jobs[0].xi))
