"""The optimizer on the analytic objective: stages, hand-over, infeasible designs, failures, resume, workers."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import optuna
import pytest

from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.objective import AnalyticObjective
from hexdesign.optimize.study import StudyRunner


def stages(*specs):
    return [StageConfig(**s) for s in specs]


def runner(tmp_path, st, objective=None, dim=6, name="s", batch=1, feasible_only=True):
    cfg = OptimizerConfig(stages=st, storage=f"sqlite:///{tmp_path}/o.db", study_name=name, batch_size=batch, feasible_only=feasible_only)
    return StudyRunner(objective or AnalyticObjective(dim=dim), cfg, dim, heartbeat_s=1)


def test_bo_then_cmaes_improve_on_the_sobol_points_and_cmaes_starts_at_the_best(tmp_path):
    r = runner(tmp_path, stages({"name": "sobol", "kind": "sobol", "budget": 8}, {"name": "bo", "kind": "gp", "budget": 10},
                                {"name": "cmaes", "kind": "cmaes", "budget": 18, "popsize": 6, "sigma0": 0.15}))
    r.run()
    best = lambda stage: max(t.value for t in r.trials(stage))
    assert len(r.trials("sobol")) == 8 and len(r.trials("bo")) == 10 and len(r.trials("cmaes")) == 18
    assert best("bo") > best("sobol")
    assert max(best("cmaes"), best("bo")) >= best("bo") and r.best().user_attrs["stage"] in ("bo", "cmaes")
    bo_best = max(r.trials("bo") + r.trials("sobol"), key=lambda t: t.value)
    np.testing.assert_allclose(r.study.user_attrs["cmaes_x0:cmaes"], r.xi_of(bo_best))
    # CMA-ES samples its first generation around that point
    first_gen = [r.xi_of(t) for t in r.trials("cmaes") if t.user_attrs["generation"] == 0]
    assert np.linalg.norm(np.mean(first_gen, 0) - r.xi_of(bo_best)) < 0.25
    assert {t.user_attrs["sampler"] for t in r.trials("sobol")} == {"QMCSampler"}
    assert {t.user_attrs["sampler"] for t in r.trials("bo")} == {"PrunedAwareGPSampler"}  # optuna's GP that also sees pruned designs


def test_infeasible_designs_are_never_trained(tmp_path):
    obj = AnalyticObjective(dim=4, infeasible_below=0.5)
    r = runner(tmp_path, stages({"name": "rand", "kind": "random", "budget": 30}), obj, dim=4, feasible_only=False)
    r.run()
    infeasible = [t for t in r.trials() if not t.user_attrs["feasible"]]
    assert infeasible and all(t.value == 0.0 for t in infeasible)
    assert obj.trained == 30 - len(infeasible)
    (tmp_path / "fo").mkdir()
    obj = AnalyticObjective(dim=4, infeasible_below=0.5)  # feasible_only (the default): none is even proposed
    r = runner(tmp_path / "fo", stages({"name": "rand", "kind": "random", "budget": 30}), obj, dim=4)
    r.run()
    assert obj.trained == 30 and all(t.user_attrs["feasible"] for t in r.trials())


def test_broken_evaluations_are_recorded_failed_and_the_study_goes_on(tmp_path):
    obj = AnalyticObjective(dim=3, nan_above=0.8, raise_above=0.9)
    r = runner(tmp_path, stages({"name": "rand", "kind": "random", "budget": 40}), obj, dim=3)
    r.run()
    failed = r.trials("rand", (optuna.trial.TrialState.FAIL,))
    assert failed and all("error" in t.user_attrs for t in failed)
    assert any("NaN" in t.user_attrs["error"] or "nan" in t.user_attrs["error"] for t in failed)
    assert any("RuntimeError" in t.user_attrs["error"] for t in failed)
    assert len(r.counted("rand")) == 40 and len(r.trials("rand")) == 40 - len(failed)


def test_patience_stops_a_stage_early(tmp_path):
    obj = AnalyticObjective(dim=2)
    r = runner(tmp_path, stages({"name": "rand", "kind": "random", "budget": 500, "patience": 5}), obj, dim=2)
    r.run()
    assert len(r.trials("rand")) < 500


def _analytic(tmp_path, *extra):
    return ["experiment=analytic", "tracking=mlflow", f"tracking.tracking_uri=sqlite:///{tmp_path}/mlflow.db",
            f"tracking.artifact_root={tmp_path}/art", f"optimizer.storage=sqlite:///{tmp_path}/study.db", "heartbeat_s=1", *extra]


def _optimize_cmd(tmp_path, *extra):
    return [sys.executable, "-m", "hexdesign.apps.optimize", *_analytic(tmp_path, *extra)]


def _wait_for_complete(study, n: int, timeout_s: float = 120) -> None:
    """Until the study (a callable loading it) has n COMPLETE trials, or timeout_s passed (the storage may not exist yet)."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        time.sleep(0.5)
        try:
            if len(study().get_trials(states=(optuna.trial.TrialState.COMPLETE,))) >= n:
                return
        except Exception:
            pass


def _study_in(out, tmp_path, *extra):
    from hexdesign.checked_config import app_config
    from hexdesign.optimize.run import run_study

    return run_study(app_config("optimize", _analytic(tmp_path, *extra)), out)


def test_ctrl_c_ends_in_one_line_and_the_same_command_resumes(tmp_path):
    """SIGINT (Ctrl-C, `timeout -s INT` on the GPU visits) mid-study: one line naming how to go on, exit code 130, no
    traceback; what finished stays and the same command completes the budgets."""
    cmd = _optimize_cmd(tmp_path, "objective.delay_s=0.3", f"hydra.run.dir={tmp_path}/run1")
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    study = lambda: optuna.load_study(study_name="analytic", storage=f"sqlite:///{tmp_path}/study.db")
    _wait_for_complete(study, 5)
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 130 and "Traceback" not in err, err[-3000:]
    assert err.strip().splitlines()[-1] == (f"interrupted: nothing finished is lost; the same command resumes study 'analytic' in "
                                            f"sqlite:///{tmp_path}/study.db (this run's folder: hydra.run.dir={tmp_path}/run1)"), err[-3000:]
    done = len(study().get_trials(states=(optuna.trial.TrialState.COMPLETE,)))
    assert 5 <= done < 44
    r = subprocess.run(_optimize_cmd(tmp_path, f"hydra.run.dir={tmp_path}/run2"), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "resumed study 'analytic'" in r.stdout, r.stderr[-3000:]
    assert len(study().get_trials(states=(optuna.trial.TrialState.COMPLETE,))) == 44


def test_ctrl_c_inside_a_database_write_still_records_the_run_and_ends_as_an_interrupt(tmp_path):
    """Ctrl-C can land while a connection holds SQLite's write lock (inside optuna's or MLflow's commit); its frame,
    kept alive by the interrupt's traceback, would hold the lock while the run's bookkeeping waits on it (120 s, then
    a database error in place of the interrupt). The run must record its time and end as an interrupt, at once."""
    import sqlite3

    from hexdesign.optimize.run import RUN_TIME, run_study
    from tests.conftest import compose_obj

    db = tmp_path / "study.db"

    class InterruptedInCommit(AnalyticObjective):
        calls = 0

        def evaluate(self, xs, names=None):
            type(self).calls += 1
            if type(self).calls == 3:
                held = sqlite3.connect(db)  # only this frame refers to it
                held.execute("BEGIN IMMEDIATE")  # the write lock, as inside a commit
                raise KeyboardInterrupt
            return super().evaluate(xs)

    cfg = compose_obj("optimize", ["experiment=analytic", "tracking=none", f"optimizer.storage=sqlite:///{db}", "heartbeat_s=1"])
    t0 = time.time()
    with pytest.raises(KeyboardInterrupt):
        run_study(cfg, tmp_path / "run", objective=InterruptedInCommit(dim=cfg.design.dim))
    assert time.time() - t0 < 60
    runs = [v for k, v in optuna.load_study(study_name="analytic", storage=f"sqlite:///{db}").user_attrs.items() if k.startswith(RUN_TIME)]
    assert [r["status"] for r in runs] == ["KILLED"] and (tmp_path / "run" / "history.csv").exists()


@pytest.mark.slow  # one kill at a friendly instant: tests/test_study_chaos.py kills 4 workers at random instants in CI
def test_kill_9_then_resume_loses_and_repeats_nothing(tmp_path):
    cmd = _optimize_cmd(tmp_path, "objective.delay_s=0.3", f"hydra.run.dir={tmp_path}/run1")
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    study = lambda: optuna.load_study(study_name="analytic", storage=f"sqlite:///{tmp_path}/study.db")
    _wait_for_complete(study, 10)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    done_before = {t.number: (t.params, t.value) for t in study().get_trials(states=(optuna.trial.TrialState.COMPLETE,))}
    assert 10 <= len(done_before) < 44
    # the same command again at once: a dead pid of this host frees its slots without waiting for a lease
    r = subprocess.run(_optimize_cmd(tmp_path, f"hydra.run.dir={tmp_path}/run2"), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert len([x for x in r.stdout.splitlines() if "resumed study 'analytic'" in x]) == 1
    trials = study().get_trials()
    complete = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    for n, (params, value) in done_before.items():  # nothing finished is lost or changed
        t = next(t for t in complete if t.number == n)
        assert t.params == params and t.value == value
    per_stage = {s: len([t for t in complete if t.user_attrs["stage"] == s]) for s in ("sobol", "bo", "cmaes")}
    assert per_stage == {"sobol": 8, "bo": 12, "cmaes": 24}  # no evaluation repeated beyond the budgets
    keys = [(t.user_attrs["generation"], t.user_attrs["index"]) for t in complete if t.user_attrs["stage"] == "cmaes"]
    assert len(keys) == len(set(keys))
    s = json.loads((tmp_path / "run2" / "summary.json").read_text())
    assert s["n_evaluations"] == per_stage and s["best_task_performance"] > 9.0
    # MLflow: the killed evaluation is KILLED, none is left RUNNING
    from mlflow.tracking import MlflowClient

    c = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    runs = c.search_runs([c.get_experiment_by_name("hexdesign").experiment_id])
    statuses = [x.info.status for x in runs]
    assert "RUNNING" not in statuses
    children = [x for x in runs if x.data.tags.get("mlflow.parentRunId") == s["mlflow_parent_run_id"]]
    finished = {int(x.data.tags["hexdesign.trial"]) for x in children if x.info.status == "FINISHED"}
    assert {t.number for t in complete} <= finished  # every finished evaluation has its finished MLflow run


def test_three_workers_on_one_storage_lose_and_duplicate_nothing(tmp_path):
    cmd = lambda i: [*_optimize_cmd(tmp_path, "objective.delay_s=0.05", f"hydra.run.dir={tmp_path}/w{i}"), "tracking=none",
                     "optimizer.stages=[{name: rand, kind: random, budget: 45, patience: 0, seed: 0}]"]
    procs = [subprocess.Popen(cmd(i), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for i in range(3)]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert all(p.returncode == 0 for p in procs), errs
    trials = optuna.load_study(study_name="analytic", storage=f"sqlite:///{tmp_path}/study.db").get_trials()
    complete = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE and not t.user_attrs.get("rejected")]
    assert len(complete) == 45  # exactly the budget: slots are claimed in the ledger (a rejected draw is a trial, not in it)
    rejected = [(t.user_attrs["slot"], t.user_attrs["draw"]) for t in trials if t.user_attrs.get("rejected")]
    assert len(set(rejected)) == len(rejected)  # each rejected draw told once, whichever worker drew it
    assert len({t.number for t in complete}) == len(complete)
    assert not [t for t in trials if t.state in (optuna.trial.TrialState.RUNNING, optuna.trial.TrialState.WAITING)]


@pytest.mark.timeout(660)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_a_study_sends_its_evaluations_through_the_submitit_local_launcher(tmp_path):
    """In a sweep folder that holds an earlier run's jobs (a study resumed in place), the new jobs number on after them."""
    for n in range(3):
        (tmp_path / "sw" / str(n)).mkdir(parents=True)
        (tmp_path / "sw" / str(n) / "earlier.txt").write_text(str(n))
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.optimize", "-m", "--config-dir", "sweeps", "+sweep=optimize_local",
                        "experiment=analytic", f"optimizer.storage=sqlite:///{tmp_path}/s.db", f"hydra.sweep.dir={tmp_path}/sw",
                        "optimizer.stages=[{name: sobol, kind: sobol, budget: 3},{name: cmaes, kind: cmaes, budget: 3, popsize: 3}]"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    s = json.loads((tmp_path / "sw" / "summary.json").read_text())
    assert s["n_evaluations"] == {"sobol": 3, "cmaes": 3}
    outcomes = sorted(tmp_path.glob("sw/*/outcome.json"))
    assert len(outcomes) == 6  # one launcher job per evaluation
    assert sorted(int(p.parent.name) for p in outcomes) == list(range(3, 9))
    assert [(tmp_path / "sw" / str(n) / "earlier.txt").read_text() for n in range(3)] == ["0", "1", "2"]
    assert list(tmp_path.glob("sw/.submitit/*/*_result.pkl"))
    values = sorted(json.loads(p.read_text())["value"] for p in outcomes)
    complete = optuna.load_study(study_name="analytic", storage=f"sqlite:///{tmp_path}/s.db").get_trials()
    assert sorted(t.value for t in complete) == pytest.approx(values)


def test_airframe_objective_trains_a_batch_in_one_simulation(tmp_path, design_of, constants):
    from hexdesign.evaluation.config import EvaluationConfig
    from hexdesign.evaluation.halving import AirframeEvaluator
    from hexdesign.optimize.airframe_objective import AirframeObjective
    from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
    from tests.rlutil import tiny_cfg

    ev = AirframeEvaluator(TaskConfig(), MotorConfig(), SimConfig(), tiny_cfg(envs_per_seed=8, horizon=2, minibatch_size=16, update_epochs=1),
                           EvaluationConfig(seeds=2, epochs=[1], keep=[1], ranking_episodes=4, final_episodes=4))
    calls = []
    orig = ev.evaluate_many
    ev.evaluate_many = lambda afs, progress=None, **kw: calls.append(len(afs)) or orig(afs, progress, **kw)
    obj = AirframeObjective(design_of("hex15"), constants, ev, tmp_path, render=False)
    rng = np.random.default_rng(0)
    outs = obj.evaluate([rng.random(15) for _ in range(3)])
    assert len(calls) == 1  # the feasible designs of the batch were trained together
    assert all(o.value is not None for o in outs)
    assert calls == [3]  # infeasible ones among them score 0 inside evaluate_many, untrained
    assert all(("policy" in o.artifacts) == o.feasible for o in outs)


@pytest.mark.timeout(600)
def test_resuming_a_study_under_other_objective_settings_is_refused_and_changes_nothing(tmp_path):
    from hexdesign.errors import ConfigError

    small = "optimizer.stages=[{name: sobol, kind: sobol, budget: 3}]"
    _study_in(tmp_path / "run1", tmp_path, small, "tracking=none")
    study = lambda: optuna.load_study(study_name="analytic", storage=f"sqlite:///{tmp_path}/study.db")
    before = [(t.number, t.params, t.value) for t in study().get_trials()]
    # how it runs may change (a slower objective, another xi): the same study resumes
    _study_in(tmp_path / "run2", tmp_path, small, "tracking=none", "objective.delay_s=0.01")
    # what it measures may not: a clear error naming the field, the study untouched, no results written
    with pytest.raises(ConfigError) as changed:
        _study_in(tmp_path / "run3", tmp_path, small, "tracking=none", "objective.infeasible_below=0.2")
    assert "objective.infeasible_below" in str(changed.value) and "other objective settings" in str(changed.value)
    assert [(t.number, t.params, t.value) for t in study().get_trials()] == before
    assert not (tmp_path / "run3" / "history.csv").exists() and not (tmp_path / "run3" / "summary.json").exists()


def test_objective_settings_cover_what_is_measured_and_skip_how_it_runs():
    from hexdesign.optimize.fingerprint import objective_settings
    from tests.conftest import compose_cfg

    base = objective_settings(compose_cfg("optimize", ["experiment=smoke"]))
    assert {"evaluation.epochs", "ppo.curriculum_start", "task.gate_size_m", "airframe.k_f", "sim.dt_s"} <= set(base)
    assert not {"design.xi", "evaluation.name", "sim.device", "ppo.cuda_graph", "optimizer.batch_size"} & set(base)
    assert objective_settings(compose_cfg("optimize", ["experiment=smoke", "sim.device=cuda", "optimizer.batch_size=4"])) == base
    assert objective_settings(compose_cfg("optimize", ["experiment=smoke", "evaluation.epochs=[10]"])) != base


LATER_FIELDS = ("motor.discretization", "motor.reset", "sim.action_latency_steps", "sim.damping", "sim.drag", "sim.disturbance",
                "sim.obs_noise", "sim.randomization", "task.reward")  # fields that joined the objective after studies existed


def test_a_study_stored_before_a_field_existed_resumes_at_its_default_and_is_refused_off_it():
    """Fields added later (motor.discretization, sim.damping, ...) default to the behaviour from before they
    existed: the H100 task B study, stored without them, must resume under the defaults and only there."""
    from hexdesign.errors import ConfigError
    from hexdesign.optimize.fingerprint import ATTR, check_same_objective, objective_defaults, objective_settings
    from tests.conftest import compose_cfg

    dcfg = compose_cfg("optimize", ["experiment=smoke"])
    now, defaults = objective_settings(dcfg), objective_defaults(dcfg)
    old = {k: v for k, v in now.items() if not k.startswith(LATER_FIELDS)}
    assert len(old) < len(now) and any(k.startswith("sim.damping") for k in now) and "motor.discretization" in now
    study = optuna.create_study()
    study.set_user_attr(ATTR, old)
    check_same_objective(study, now, "memory", defaults)  # resumes, and completes the stored settings
    assert study.user_attrs[ATTR] == now
    study.set_user_attr(ATTR, old)
    off_cfg = compose_cfg("optimize", ["experiment=smoke", "sim.damping.linear_per_s=0.01", "motor.reset=uniform_thrust"])
    with pytest.raises(ConfigError) as e:
        check_same_objective(study, objective_settings(off_cfg), "memory", objective_defaults(off_cfg))
    assert e.value.field == "motor.reset" and "sim.damping.linear_per_s" in str(e.value)
    assert study.user_attrs[ATTR] == old  # a refusal changes nothing


def test_a_study_stored_before_the_reward_weights_existed_resumes_and_a_changed_weight_is_refused():
    """task.reward.* joined the objective settings later: a study stored without them ran with the defaults."""
    from hexdesign.errors import ConfigError
    from hexdesign.optimize.fingerprint import ATTR, check_same_objective, objective_defaults, objective_settings
    from tests.conftest import compose_cfg

    dcfg = compose_cfg("optimize", ["experiment=smoke"])
    now = objective_settings(dcfg)
    assert "task.reward.gates" in now
    study = optuna.create_study()
    study.set_user_attr(ATTR, {k: v for k, v in now.items() if not k.startswith("task.reward.")})
    check_same_objective(study, now, "memory", objective_defaults(dcfg))
    changed = compose_cfg("optimize", ["experiment=smoke", "task.reward.gates=5"])
    with pytest.raises(ConfigError, match="task.reward.gates"):
        check_same_objective(study, objective_settings(changed), "memory", objective_defaults(changed))


def test_a_field_added_to_any_schema_later_needs_no_list_to_resume_old_studies(monkeypatch):
    """The rule, not a list: a field added to a schema (here a new PPO setting) is accepted at its default by a study
    stored before it existed, and refused off it, without anyone registering the field."""
    import dataclasses

    from hexdesign.errors import ConfigError
    from hexdesign.optimize.fingerprint import ATTR, check_same_objective, objective_defaults, objective_settings
    from hexdesign.rl import config as rl_config
    from tests.conftest import compose_cfg

    stored = objective_settings(compose_cfg("optimize", ["experiment=smoke"]))
    newer = dataclasses.make_dataclass("PPOConfig", [("future_knob", float, dataclasses.field(default=0.5))], bases=(rl_config.PPOConfig,))
    dcfg = compose_cfg("optimize", ["experiment=smoke"])
    from omegaconf import OmegaConf

    for value, accepted in ((0.5, True), (0.9, False)):
        ppo = OmegaConf.merge(OmegaConf.structured(newer), OmegaConf.to_container(dcfg.ppo))
        ppo.future_knob = value
        cfg = OmegaConf.merge(dcfg, {})
        OmegaConf.set_struct(cfg, False)
        cfg.ppo = ppo
        settings, defaults = objective_settings(cfg), objective_defaults(cfg)
        assert settings["ppo.future_knob"] == json_of(value) and defaults["ppo.future_knob"] == "0.5"
        study = optuna.create_study()
        study.set_user_attr(ATTR, stored)
        if accepted:
            check_same_objective(study, settings, "memory", defaults)
        else:
            with pytest.raises(ConfigError, match="ppo.future_knob"):
                check_same_objective(study, settings, "memory", defaults)


def json_of(v) -> str:
    return json.dumps(v, sort_keys=True)


def test_the_committed_headline_study_resumes_under_its_gpu_session_command(tmp_path):
    """docs/results/study/paper_task_b.db (the headline study, carried to every GPU visit) must resume under the
    command docs/gpu_session.sh's `headline` stage runs, whatever was added to the settings since it was stored:
    a field added off its schema default, or a run-time option missing from IGNORED, would have the visit refused
    after its boot. The speed options (ppo.loss_impl, compile_loss, ...) must not refuse it either."""
    import shutil

    from hexdesign.optimize.fingerprint import ATTR, check_same_objective, objective_defaults, objective_settings
    from tests.conftest import compose_cfg

    db = tmp_path / "paper_task_b.db"
    shutil.copy(Path(__file__).resolve().parents[1] / "docs" / "results" / "study" / "paper_task_b.db", db)
    study = optuna.load_study(study_name="paper_task_b", storage=f"sqlite:///{db}")
    stored = dict(study.user_attrs[ATTR])
    headline = ["experiment=paper_task_b", "evaluation=quick", "tracking=none", "optimizer.batch_size=8", "optimizer.feasible_only=true"]
    for overrides in (headline, headline + ["ppo.loss_impl=torchrl", "ppo.compile_loss=true", "ppo.matmul_precision=high",
                                            "ppo.compile_mode=max-autotune-no-cudagraphs"]):
        dcfg = compose_cfg("optimize", overrides)
        check_same_objective(study, objective_settings(dcfg), "the committed storage", objective_defaults(dcfg))
    assert stored.items() <= study.user_attrs[ATTR].items()  # what was stored stays; only the missing defaults are added


@pytest.mark.parametrize("experiment", ["analytic", "smoke", "paper_task_b"])
@pytest.mark.parametrize("optimizer", ["tpe", "random", "cmaes"])
def test_an_optimizer_on_the_command_line_replaces_the_presets_stages(experiment, optimizer):
    from tests.conftest import compose_cfg

    default = compose_cfg("optimize", [f"experiment={experiment}"]).optimizer
    chosen = compose_cfg("optimize", [f"experiment={experiment}", f"optimizer={optimizer}"]).optimizer
    alone = compose_cfg("optimize", [f"optimizer={optimizer}"]).optimizer
    assert [s.name for s in chosen.stages] == [s.name for s in alone.stages] != [s.name for s in default.stages]
    assert chosen.study_name == default.study_name and chosen.storage == default.storage  # the preset's study stays


def test_a_studys_summary_holds_its_cost_over_every_run(tmp_path):
    """Issue 21: a study run over several visits says what it cost in all (runs, seconds by device, evaluations)."""
    from hexdesign.checked_config import app_config
    from hexdesign.optimize.run import run_study

    overrides = ["experiment=analytic", "tracking=none", f"optimizer.storage=sqlite:///{tmp_path}/study.db",
                 "optimizer.stages=[{name: sobol, kind: sobol, budget: 3}]"]
    first = run_study(app_config("optimize", overrides), tmp_path / "run1").summary["cost"]
    overrides[-1] = "optimizer.stages=[{name: sobol, kind: sobol, budget: 5}]"  # a second visit raises the budget
    again = run_study(app_config("optimize", overrides), tmp_path / "run2").summary["cost"]
    assert first["runs"] == 1 and again["runs"] == 2
    assert first["evaluations"] == 3 and again["evaluations"] == 5
    assert set(again["wall_s_by_device"]) == {"cpu"} and again["wall_s_by_device"]["cpu"] >= first["wall_s_by_device"]["cpu"]
    assert again["pruned"] == 0 and again["rejected"] >= 0
