"""Issue #15, items 5-8, in-process: every setting the issue's table names is refused by the shared
load_config path (one ConfigError naming the field and the value); damaged storages, devices that cannot
run, non-finite evaluations and impossible logs are caught where the apps call them."""

from __future__ import annotations

import dataclasses
import sqlite3

import numpy as np
import pandas as pd
import pytest
import torch
from hydra import compose

from hexdesign.checked_config import checked_config as load_config
from hexdesign.design.build import build_airframe
from hexdesign.errors import ConfigError, NonFiniteError
from hexdesign.evaluation.config import EvaluationConfig
from hexdesign.evaluation.halving import AirframeEvaluator
from hexdesign.optimize.storage import check_storage
from hexdesign.rl.config import PPOConfig
from hexdesign.sim import devices
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim2real.motor_fit import load_log
from tests.conftest import CONF, compose_cfg, compose_obj, hydra_configs

ANALYTIC = ["experiment=analytic"]


def refusal(app: str, *overrides: str) -> ConfigError:
    """The ConfigError load_config raises for the app's config with these overrides (as RefuseBadInput calls it)."""
    with hydra_configs():
        cfg = compose(app, overrides=list(overrides), return_hydra_config=True)
        with pytest.raises(ConfigError) as e:
            load_config(cfg)
    return e.value


@pytest.mark.parametrize("app,override,field,says", [
    # the table's rows, as written
    ("inspect", "airframe.k_f=nan", "airframe.k_f", "finite"),
    ("evaluate", "airframe.k_f=nan", "airframe.k_f", "finite"),
    ("inspect", "airframe.cage_mass_kg=-1", "airframe.cage_mass_kg", "positive"),
    ("inspect", "airframe.k_f=0", "airframe.k_f", "positive"),
    ("inspect", "airframe.speed_min_rps=500 airframe.speed_max_rps=100", "airframe.speed_min_rps", "below speed_max_rps"),
    ("evaluate", "sim.dt_s=-0.01", "sim.dt_s", "(0.0001, 0.1]"),
    ("evaluate", "sim.dt_s=1e-7", "sim.dt_s", "(0.0001, 0.1]"),
    ("evaluate", "sim.dt_s=0", "sim.dt_s", "(0.0001, 0.1]"),
    ("evaluate", "evaluation.log_every=0", "evaluation.log_every", "at least 1"),
    ("evaluate", "ppo.lr_min=1 ppo.lr_max=0.1", "ppo.lr_min", "at most ppo.lr_max = 0.1"),
    ("inspect", "airframe.mass_override.mass_kg=nan", "airframe.mass_override.mass_kg", "finite"),
    ("inspect", "airframe.cage_size_m=[0.09]", "airframe.cage_size_m", "3 numbers"),
    ("inspect", "design.arm_length_m=100", "design.arm_length_m", "at most 9.95 m"),
    ("inspect", "design.arm_length_m=0.001", "design.arm_length_m", "outside the cage"),
    ("optimize", "heartbeat_s=0", "heartbeat_s", "at least 1"),
    ("optimize", "optimizer.storage=foo://", "optimizer.storage", "foo://"),
    ("inspect", "+nosuchkey=1", "nosuchkey", "no such setting"),
    ("inspect", "+airframe.k_ff=1", "airframe.k_ff", "did you mean airframe.k_f"),
    ("optimize", "+optimizer.stages.0.budgett=3", "optimizer.stages[0].budgett", "no such setting"),
    # the rest of the schemas: motor, task, ppo, optimizer, tracking, mass override, bench, compare
    ("evaluate", "motor.tau_up_s=0", "motor.tau_up_s", "positive"),
    ("evaluate", "task.episode_s=1e9", "task.episode_s", "(0, 600]"),
    ("evaluate", "task.crash_tilt_deg=nan", "task.crash_tilt_deg", "finite"),
    ("evaluate", "task.reward.crash=inf", "task.reward.crash", "finite"),
    ("evaluate", "task.reward.tilt_free_deg=200", "task.reward.tilt_free_deg", "[0, 180]"),
    ("evaluate", "ppo.gamma=1.5", "ppo.gamma", "(0, 1]"),
    ("evaluate", "sim.max_body_rate_rad_s=-1", "sim.max_body_rate_rad_s", "positive"),
    ("optimize", "optimizer.stages.0.budget=-1", "optimizer.stages[0].budget", "at least 0"),
    ("optimize", "optimizer.batch_size=0", "optimizer.batch_size", "at least 1"),
    ("optimize", "experiment=analytic objective=fidelity objective.epochs=[]", "objective.epochs", "non-empty list"),
    ("optimize", "experiment=analytic objective=fidelity objective.epochs=[100,0]", "objective.epochs", "got [100, 0]"),
    ("optimize", "experiment=analytic objective=fidelity objective.seeds=0", "objective.seeds", "at least 1"),
    ("optimize", "tracking.tracking_uri=foo://x", "tracking.tracking_uri", "foo://x"),
    ("optimize", "design=planar", "design", "encoding"),
    ("inspect", "airframe.mass_override.com_m=[0,0]", "airframe.mass_override.com_m", "3 numbers"),
    ("inspect", "airframe.mass_override.inertia_kgm2=[[1,0,0],[0,1,0],[0,0,-1]]", "airframe.mass_override.inertia_kgm2", "positive-definite"),
    ("inspect", "airframe.mass_override.inertia_kgm2=[[1,0.5,0],[0,1,0],[0,0,1]]", "airframe.mass_override.inertia_kgm2", "symmetric"),
    ("bench", "target=nope", "target", "one of"),
    ("bench", "steps=0", "steps", "at least 1"),
    ("bench", "gain_sampler=cmaes", "gain_sampler", "'tpe' or 'gp'"),
    ("bench", "gain_configs=[both,nope]", "gain_configs[1]", "one of"),
    ("bench", "gain_configs=[both]", "gain_configs", "must include 'baseline'"),
    ("evaluate", "ppo.loss_impl=clip", "ppo.loss_impl", "'native' or 'torchrl'"),
    ("evaluate", "ppo.compile_loss=true ppo.compile_mode=reduce-overhead", "ppo.compile_mode", "got 'reduce-overhead'"),
    ("evaluate", "ppo.compile_mode=max-autotune-no-cudagraphs", "ppo.compile_mode", "needs ppo.compile_loss=true"),
    ("evaluate", "ppo.matmul_precision=tf32", "ppo.matmul_precision", "highest, high, medium, got 'tf32'"),
    ("compare", "compare=smoke compare.repeats=0", "compare.repeats", "at least 1"),
    ("compare", "compare=smoke compare.batching=each", "compare.batching", "['together', 'per_design'], got 'each'"),
    ("optimize", "reference_design=nosuch", "reference_design", "'nosuch' is not among the design options"),
    # found by an adversarial hunt (2026-12-17): accepted, then a traceback or a meaningless result after the training
    ("inspect", "airframe.k_f=1e39", "airframe.k_f", "finite in float32"),
    ("evaluate", "task.gate_size_m=1e300", "task.gate_size_m", "finite in float32"),
    ("evaluate", "sim.randomization.mass_scale=[1,1e300]", "sim.randomization.mass_scale[1]", "finite in float32"),
    ("inspect", "airframe.propeller_diameter_m=10", "airframe.propeller_diameter_m", "at most 1"),
    ("inspect", "design.r_m=1e30", "design.r_m", "at most 10"),
    ("inspect", "airframe.cage_size_m=[1e30,1,1]", "airframe.cage_size_m[0]", "at most 10"),
    ("inspect", "airframe.mass_override.com_m=[-1e30,0,0]", "airframe.mass_override.com_m[0]", "at most 10"),
    ("inspect", "envelope_directions=100000000", "envelope_directions", "at most 4096"),
    ("evaluate", "tracking.tracking_uri=garbage", "tracking.tracking_uri", "must be a database URL"),
    ("evaluate", "tracking.tracking_uri=", "tracking.tracking_uri", "got ''"),
    ("evaluate", "tracking.tracking_uri=file:///tmp/mlruns", "tracking.tracking_uri", "MLflow server"),
    ("evaluate", "evaluation.epochs=[0] evaluation.keep=[1]", "evaluation.epochs[0]", "at least 1"),
    ("evaluate", "evaluation.seeds=1000000000", "evaluation.seeds", "at most 1024"),
    ("evaluate", "ppo.envs_per_seed=1000000000000", "ppo.envs_per_seed", "at most 1,048,576"),
    ("evaluate", "ppo.horizon=0", "ppo.horizon", "at least 1, got 0"),
    ("evaluate", "evaluation.epochs=[] evaluation.keep=[]", "evaluation.epochs", "at least one halving stage"),
    # counts and steps a typo turns into months, or into a traceback deep inside (found by a newcomer's audit)
    ("evaluate", "ppo.horizon=1000000000000 ppo.minibatch_size=512", "ppo.horizon", "at most 4096"),
    ("evaluate", "ppo.envs_per_seed=1048576 ppo.horizon=32", "ppo.horizon", "envs_per_seed * horizon = 33,554,432 samples"),
    ("evaluate", "ppo.lr_max=1e30 ppo.lr=1e30", "ppo.lr_max", "at most 1 "),
    ("evaluate", "evaluation.epochs=[1000000000000] evaluation.keep=[1]", "evaluation.epochs[0]", "at most 100,000"),
    ("evaluate", "evaluation.first_seed=9223372036854775807", "evaluation.first_seed", "a 32-bit seed"),
    ("evaluate", "evaluation.first_seed=2147483647", "evaluation.first_seed", "32-bit"),
    ("optimize", "experiment=analytic optimizer.stages.0.budget=1000000000000", "optimizer.stages[0].budget", "at most 100,000"),
    ("optimize", "experiment=analytic optimizer.stages.0.seed=5000000000", "optimizer.stages[0].seed", "a 32-bit seed"),
    ("optimize", "experiment=analytic optimizer.stages.1.seed=-1", "optimizer.stages[1].seed", "at least 0"),
    # a stage's every number, whatever its kind: sigma0 and popsize are cmaes's, and still typos on a gp or sobol stage
    ("optimize", "experiment=analytic optimizer.stages.1.sigma0=nan", "optimizer.stages[1].sigma0", "must be finite, got nan"),
    ("optimize", "experiment=analytic optimizer.stages.1.sigma0=inf", "optimizer.stages[1].sigma0", "must be finite, got inf"),
    ("optimize", "experiment=analytic optimizer.stages.0.sigma0=0", "optimizer.stages[0].sigma0", "must be in (0, 1], got 0"),
    ("optimize", "experiment=analytic optimizer.stages.2.sigma0=-0.1", "optimizer.stages[2].sigma0", "must be in (0, 1], got -0.1"),
    ("optimize", "experiment=analytic optimizer.stages.1.popsize=1", "optimizer.stages[1].popsize", "at least 2, got 1"),
    ("optimize", "experiment=analytic optimizer.stages.2.popsize=1000000000", "optimizer.stages[2].popsize", "at most 100,000"),
    ("evaluate", "sim.action_latency_steps=1000", "sim.action_latency_steps", "not below the episode's 500 steps"),
    ("evaluate", "task.reward.no_progress_margin_m=-5", "task.reward.no_progress_margin_m", ">= 0"),
    ("evaluate", "task.reward.body_rate_free_rad_s=-5", "task.reward.body_rate_free_rad_s", ">= 0"),
    ("play", "policy=p.pt design=planar sim.dt_s=0.1 task.episode_s=0.05", "sim.dt_s", "longer than the episode"),
    ("play", "policy=p.pt design=planar episodes=100000000", "episodes", "at most 4096"),
    ("bench", "sim.dt_s=0.1 task.episode_s=0.05", "sim.dt_s", "longer than the episode"),
    ("bench", "sizes=[]", "sizes", "at least one entry"),
    ("bench", "train_runs=[]", "train_runs", "at least one entry"),
    ("bench", "designs=[nosuch]", "designs[0]", "'nosuch' is not among the design options"),
    ("bench", "designs=[hex15]", "designs[0]", "is an encoding"),
    ("bench", "gain_configs=[baseline,baseline]", "gain_configs", "must not name one twice"),
    ("optimize", "experiment=smoke reference_design=hex15", "reference_design", "'hex15' is an encoding"),
    ("optimize", "experiment=analytic heartbeat_s=1000000000000", "heartbeat_s", "at most 86,400"),
    ("optimize", "experiment=analytic objective.delay_s=1e6", "objective.delay_s", "at most 3600"),
    ("optimize", "experiment=analytic objective.optimum=nan", "objective.optimum", "finite"),
    ("optimize", "experiment=analytic optimizer.stages.0.budget=0 optimizer.stages.1.budget=0 optimizer.stages.2.budget=0",
     "optimizer.stages", "every stage has budget 0"),
    ("optimize", "experiment=analytic optimizer.stages.0.name=", "optimizer.stages[0].name", "non-empty name"),
    # a SQLite study's checkpoints go to <storage>-checkpoints/<study_name>/: a name a folder can take
    ("optimize", "experiment=analytic optimizer.study_name=a/b", "optimizer.study_name", "without '/' (its checkpoints go to a folder"),
    ("optimize", "experiment=analytic optimizer.study_name=a\\\\b", "optimizer.study_name", "without '\\\\'"),
    ("optimize", "experiment=analytic optimizer.study_name=..", "optimizer.study_name", "not '.' or '..'"),
    ("optimize", "experiment=analytic optimizer.study_name=" + "x" * 256, "optimizer.study_name", "at most 255 bytes long"),
    ("optimize", "experiment=analytic optimizer.study_name=", "optimizer.study_name", "must not be empty"),
    ("optimize", "experiment=analytic optimizer.batch_size=1000000000", "optimizer.batch_size", "at most 1024"),
    ("compare", "compare=smoke compare.optimized.name=planar", "compare.optimized.name", "also a baseline's name"),
    ("compare", "compare=smoke compare.optimized.name=a/b", "compare.optimized.name", "without '/'"),
    ("compare", "compare=smoke compare.optimized.name=", "compare.optimized.name", "non-empty"),
    ("compare", "compare=smoke compare.baselines=[planar,planar]", "compare.baselines", "must not name one twice"),
    ("compare", "compare=smoke compare.variants=[default,default]", "compare.variants", "must not name one twice"),
    ("compare", "compare=smoke compare.baselines=[]", "compare.baselines", "at least one baseline"),
    ("compare", "compare=smoke compare.optimized.encoding=nosuch", "compare.optimized.encoding", "not among the design options"),
    ("compare", "compare=smoke compare.optimized.encoding=planar", "compare.optimized.encoding", "is a fixed design"),
    ("compare", "compare=smoke compare.optimized.xi=[0.5]", "compare.optimized.xi", "has 15 coordinates, got 1"),
    ("compare", "compare=smoke compare.ppo_overrides=[garbage]", "compare.ppo_overrides", "on variant 'default'"),
    ("compare", "compare=smoke compare.ppo_overrides=['gamma=5']", "compare.ppo_overrides", "ppo.gamma: must be in (0, 1], got 5.0"),
    ("compare", "compare=smoke compare.sensitivity.fields=[episode_s] compare.sensitivity.scales=[0.0001]", "compare.sensitivity.scales",
     "task 'task_b' with episode_s x 0.0001: sim.dt_s"),
    ("compare", "compare=smoke compare.sensitivity.fields=[jump_probability] compare.sensitivity.scales=[100]",
     "compare.sensitivity.scales", "task.jump_probability: must be in [0, 1], got 5.0"),
    ("compare", "compare=smoke compare.repeats=1000000000", "compare.repeats", "at most 1000"),
    # a field that is 0 on the sensitivity task stays 0 at every scale: its rows would repeat the unscaled task's
    ("compare", "compare=smoke compare.sensitivity.task=smoke", "compare.sensitivity.fields",
     "on task 'smoke' scaling jump_probability, jump_lateral_m measures nothing (jump_probability is 0 there; jump_lateral_m sizes "
     "jumps it never makes (jump_probability 0)): leave them out (compare.sensitivity.enabled=false)"),
    ("compare", "compare=smoke compare.sensitivity.task=smoke compare.sensitivity.fields=[jump_vertical_m,gate_size_m]",
     "compare.sensitivity.fields", "leave it out (compare.sensitivity.fields=[gate_size_m]) or choose a compare.sensitivity.task"),
    ("compare", "compare=smoke compare.sensitivity.fields=[lateral_m,gate_size_m]", "compare.sensitivity.fields",
     "scaling lateral_m measures nothing (lateral_m is 0 there)"),
    # names and fields a comparison would otherwise trip over only after its first trainings
    ("compare", "compare=smoke compare.baselines=[planar,nosuch]", "compare.baselines", "['nosuch'] is not among the design options"),
    ("compare", "compare=smoke compare.tasks=[smoke,nosuch]", "compare.tasks", "['nosuch'] is not among the task options"),
    ("compare", "compare=smoke compare.variants=[default,nosuch+dr]", "compare.variants", "['nosuch'] is not among the ppo options"),
    ("compare", "compare=smoke compare.variants=[default+dr]", "compare.variants", "sim.randomization is off"),
    ("compare", "compare=smoke compare.sensitivity.fields=[gate_size_m,nosuch]", "compare.sensitivity.fields", "['nosuch'] are not fields"),
    ("compare", "compare=smoke compare.sensitivity.fields=[reward]", "compare.sensitivity.fields", "['reward'] are not fields"),
    ("compare", "compare=smoke compare.sensitivity.scales=[]", "compare.sensitivity.scales", "at least one scale"),
    ("compare", "compare=smoke compare.sensitivity.scales=[1.0,-1.0]", "compare.sensitivity.scales[1]", "positive"),
    ("compare", "compare=smoke compare.sensitivity.task=task_a", "compare.sensitivity.task", "not one of the compared tasks"),
    ("compare", "compare=smoke compare.sensitivity.airframe_fields=[wings]", "compare.sensitivity.airframe_fields", "not among"),
])
def test_every_bad_setting_is_one_error_naming_the_field_and_value(app, override, field, says):
    e = refusal(app, *override.split())
    assert e.field == field and says in str(e)


def test_a_sensitivity_study_of_fields_that_act_on_its_task_passes():
    """The refusal of fields that are 0 on the sensitivity task leaves the others, and a study that scales nothing, alone."""
    for ov in (["compare.sensitivity.task=smoke", "compare.sensitivity.fields=[gate_size_m,init_x_m]"],
               ["compare.sensitivity.task=smoke", "compare.sensitivity.scales=[1.0]"],
               ["compare.sensitivity.task=smoke", "compare.sensitivity.enabled=false"],
               ["compare.sensitivity.fields=[jump_probability,jump_lateral_m,jump_vertical_m]"]):  # task_b: jumps
        with hydra_configs():
            load_config(compose("compare", overrides=["compare=smoke", *ov], return_hydra_config=True))


def test_the_shipped_configs_pass_validation():
    for app, ov in [("inspect", []), ("evaluate", []), ("optimize", []), ("optimize", ANALYTIC), ("bench", []), ("compare", ["compare=smoke"]),
                    ("inspect", ["design=hex15", f"design.xi=[{','.join(['0.5'] * 15)}]"]),
                    ("inspect", ["design=franchi", "design.arm_length_m=0.01"])]:
        with hydra_configs():
            cfg = compose(app, overrides=ov, return_hydra_config=True)
        load_config(cfg)


def test_a_cuda_device_without_a_usable_gpu_is_refused_first(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    devices._usability_problem.cache_clear()
    try:
        for app, ov, field in [("evaluate", "sim.device=cuda", "sim.device"), ("optimize", "sim.device=cuda:1", "sim.device"),
                               ("bench", "device=cuda", "device")]:
            e = refusal(app, ov, "evaluation.log_every=0")  # the device comes before any other check
            assert e.field == field and "no usable CUDA GPU" in str(e)
        assert refusal("evaluate", "sim.device=gpu").field == "sim.device"
    finally:
        devices._usability_problem.cache_clear()


def sqlite_study(path):
    con = sqlite3.connect(path)
    con.execute("create table t (x)")
    con.executemany("insert into t values (?)", [(i,) for i in range(3000)])
    con.commit()
    con.close()
    return path


@pytest.mark.parametrize("damage,says", [("truncate", "damaged SQLite database"), ("random", "not an SQLite database"),
                                         ("header", "damaged SQLite database")])
def test_a_damaged_sqlite_storage_is_named_and_left_untouched(tmp_path, damage, says):
    path = sqlite_study(tmp_path / "s.db")
    data = path.read_bytes()
    bad = {"truncate": data[: len(data) // 3], "random": np.random.default_rng(0).bytes(len(data)),
           "header": data[:16] + np.random.default_rng(1).bytes(len(data) - 16)}[damage]
    path.write_bytes(bad)
    with pytest.raises(ConfigError, match=says) as e:
        check_storage(f"sqlite:///{path}")
    assert e.value.field == "optimizer.storage" and path.read_bytes() == bad
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.db"]  # no journal, no new file


def test_a_good_missing_or_empty_sqlite_storage_passes(tmp_path):
    check_storage(f"sqlite:///{sqlite_study(tmp_path / 'ok.db')}")
    check_storage(f"sqlite:///{tmp_path / 'new.db'}")
    assert not (tmp_path / "new.db").exists()
    with pytest.raises(ConfigError, match="directory"):
        check_storage(f"sqlite:///{tmp_path}")


def test_a_postgresql_server_that_does_not_answer_is_named_within_seconds():
    import socket
    import time

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=f"127.0.0.1:{port}/db does not answer") as e:
        check_storage(f"postgresql://nobody:secret@127.0.0.1:{port}/db")
    assert time.perf_counter() - t0 < 10 and "secret" not in str(e.value)


@pytest.fixture(scope="module")
def franchi():
    cfg = compose_obj("inspect", ["design=franchi"])
    return build_airframe(cfg.design, cfg.airframe).airframe


def tiny_evaluator():
    return AirframeEvaluator(TaskConfig(), MotorConfig(), SimConfig(), PPOConfig(envs_per_seed=32, minibatch_size=128, hidden=[16, 16]),
                             EvaluationConfig(seeds=2, epochs=[2], keep=[1], ranking_episodes=8, final_episodes=8, log_every=1))


def test_an_evaluation_that_goes_non_finite_fails_with_its_reason(franchi):
    broken = dataclasses.replace(franchi, inertia=franchi.inertia * np.nan)  # states go NaN, then losses and weights
    with pytest.raises(NonFiniteError, match="training diverged: non-finite losses in the run of seed 0 by epoch 2"):
        tiny_evaluator().evaluate(broken)


def test_in_a_study_a_non_finite_evaluation_is_a_failed_outcome_and_the_others_are_scored(franchi, tmp_path):
    from hexdesign.optimize.airframe_objective import AirframeObjective

    cfg = compose_obj("optimize", ["design=hex15"])
    broken = dataclasses.replace(franchi, inertia=franchi.inertia * np.nan)

    class Objective(AirframeObjective):
        def _build(self, xi):
            return dataclasses.replace(super()._build(xi), airframe=broken if xi[0] > 0.5 else franchi)  # franchi hovers

    obj = Objective(cfg.design, cfg.airframe, tiny_evaluator(), tmp_path, render=False)
    good, bad = obj.evaluate([np.full(15, 0.3), np.full(15, 0.6)])
    assert bad.value is None and bad.error.startswith("NonFiniteError: training diverged")
    assert good.value is not None and np.isfinite(good.value) and good.error is None
    assert all(torch.isfinite(v).all() for v in torch.load(good.artifacts["policy"], weights_only=True).values() if torch.is_tensor(v))
    assert len(list(tmp_path.glob("*/policy.pt"))) == 1  # no policy.pt for the failed one


def test_the_trainers_weight_check_finds_the_one_broken_run(franchi):
    from tests.rlutil import tiny_cfg, tiny_trainer

    tr = tiny_trainer(franchi, [0, 1, 2], tiny_cfg())
    assert not tr.nonfinite_runs().any()
    with torch.no_grad():
        tr.model.obs_norm.var[1, 0, 3] = float("inf")
    assert tr.nonfinite_runs().tolist() == [False, True, False]


HEADER = "time_s,motor,command_rps,measured_rps\n"


@pytest.mark.parametrize("content,says", [
    (HEADER, "header but no data rows"),
    (HEADER + "0,0,100,100\n0.01,0,inf,101\n0.02,0,100,102\n", "non-finite value inf"),
    (HEADER + "0,0,100,100\n0.01,0,-120,101\n0.02,0,100,102\n", "negative speed -120"),
    (HEADER + "0,0,6000,6000\n0.01,0,6000,6001\n0.02,0,12000,6002\n", "rpm instead of rev/s"),
    (HEADER + "0,0,150,150\n0.01,0,150,150\n0.02,0,150,150\n", "never changes"),
])
def test_impossible_motor_logs_are_refused(tmp_path, content, says):
    (tmp_path / "log.csv").write_text(content)
    with pytest.raises(ConfigError, match=says) as e:
        load_log(str(tmp_path / "log.csv"), speed_max_rps=400.0)
    assert e.value.field == "data"


def test_motor_logs_are_local_files_only_and_pandas_never_resolves_a_name(tmp_path, monkeypatch):
    with pytest.raises(ConfigError, match="is a directory"):
        load_log(str(tmp_path))
    for url in ("http://127.0.0.1:9/log.csv", "https://example.org/log.csv", "s3://bucket/log.csv"):
        with pytest.raises(ConfigError, match="is a URL"):
            load_log(url)
    seen = []
    real = pd.read_csv
    monkeypatch.setattr(pd, "read_csv", lambda f, *a, **k: seen.append(f) or real(f, *a, **k))
    (tmp_path / "log.csv").write_text(HEADER + "0,0,100,100\n0.01,0,200,101\n0.02,0,200,102\n")
    load_log(str(tmp_path / "log.csv"))
    assert seen and not isinstance(seen[0], str)


@pytest.mark.parametrize("app", ["inspect", "evaluate", "optimize"])
def test_a_design_that_is_not_there_is_refused_with_the_real_designs_only(app):
    """The schemas live in the group schema/: never offered as a design, never selectable as one."""
    from pathlib import Path

    from hydra.errors import MissingConfigException

    designs = sorted(p.stem for p in (Path(CONF) / "design").glob("*.yaml"))
    for bad in ("nosuch", "baseline_schema", "baseline"):
        with pytest.raises(MissingConfigException) as e:
            compose_cfg(app, [f"design={bad}"])
        assert e.value.options == designs


def test_each_config_module_imports_first_in_a_fresh_interpreter():
    """No import cycle among the schema modules, whichever a user (or a pickled job) imports first."""
    import subprocess
    import sys

    modules = ["hexdesign.config", "hexdesign.options", "hexdesign.checked_config", "hexdesign.studies.compare_config",
               "hexdesign.studies.compare", "hexdesign.studies.report_run", "hexdesign.sim2real.config", "hexdesign.optimize.config"]
    procs = {m: subprocess.Popen([sys.executable, "-c", f"import {m}"], stderr=subprocess.PIPE, text=True) for m in modules}
    failed = {m: p.communicate(timeout=120)[1].strip().splitlines()[-1:] for m, p in procs.items()}
    assert not {m: e for m, e in failed.items() if procs[m].returncode}, failed


def test_a_storage_folder_that_did_not_exist_is_made_and_said(tmp_path, caplog):
    """`optimizer.storage=sqlite:////nonexistent/dir/x.db` made the folder silently: a mistyped folder went unseen."""
    import logging
    from types import SimpleNamespace

    from hexdesign.optimize.run import _prepare_storages

    url = f"sqlite:///{tmp_path}/new/deeper/study.db"
    cfg = SimpleNamespace(optimizer=SimpleNamespace(storage=url), tracking=SimpleNamespace(enabled=False, tracking_uri=""))
    with caplog.at_level(logging.INFO, logger="hexdesign.optimize.run"):
        _prepare_storages(cfg)
        _prepare_storages(cfg)  # the second time it exists: nothing said
    assert (tmp_path / "new" / "deeper").is_dir()
    assert [r.getMessage() for r in caplog.records] == [f"made the folder {tmp_path}/new/deeper for {url}"]
