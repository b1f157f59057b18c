"""What a new user tries first and gets wrong (a newcomer's audit, 2026-12-17): a required argument left out, a
storage that is not there, a path under a file, a silent MLflow server, `--help` with a bad option. Each is one
line naming the field, exit code 2, and nothing written: no run folder, no database file created by the lookup."""

from __future__ import annotations

import http.server
import re
import socket
import threading

import pytest

from hexdesign.errors import ConfigError
from hexdesign.optimize.storage import check_storage
from tests.test_validation_apps import refused_with_one_line, run_app


def composition_error(app: str, overrides: list[str]):
    """Hydra's ConfigCompositionException for composing `app` with `overrides` (the test fails if it composes)."""
    from hydra import compose, initialize_config_module
    from hydra.errors import ConfigCompositionException

    from hexdesign.options import CONF_MODULE

    with initialize_config_module(config_module=CONF_MODULE, version_base="1.3"), pytest.raises(ConfigCompositionException) as e:
        compose(app, overrides=overrides)
    return e.value


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # nothing listens there once the socket is closed


@pytest.fixture
def health_server():
    """A local HTTP server whose /health answers with the status in `codes[0]` (an MLflow server stands in)."""
    codes = [200]

    class Health(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 - http.server's name
            self.send_response(codes[0] if self.path == "/health" else 404)
            self.end_headers()
            self.wfile.write(b"OK")

        def log_message(self, *a):
            pass

    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Health)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{srv.server_address[1]}", codes
    srv.shutdown()


def test_a_required_argument_left_out_is_one_line_and_no_run_folder(tmp_path):
    refused_with_one_line(run_app("play", tmp_path), "policy")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("app,field", [("export", "run"), ("fit_motor", "data"), ("play", "policy")])
def test_every_required_field_is_named_in_process_too(app, field):
    from hexdesign.checked_config import app_config

    with pytest.raises(ConfigError) as missing:
        app_config(app, [])
    assert missing.value.field == field and "is required" in str(missing.value)


def test_a_run_folder_under_a_file_is_one_line(tmp_path):
    (tmp_path / "afile").write_text("x")
    refused_with_one_line(run_app("inspect", tmp_path, f"hydra.run.dir={tmp_path}/afile/run"), "hydra.run.dir")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_help_with_an_option_that_does_not_exist_prints_the_page_then_why(tmp_path):
    r = run_app("inspect", tmp_path, "design=nosuch", "--help")
    assert r.returncode == 2 and "hexdesign-inspect" in r.stdout and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and "design: no option 'nosuch'" in r.stderr and "franchi" in r.stderr


@pytest.mark.parametrize("args,says", [
    (["design=planr"], "error: design: no option 'planr' (did you mean planar?): the design options are franchi, hex15, planar,"),
    (["design=nosuch", "hydra.run.dir=x"], "error: design: no option 'nosuch': the design options are franchi,"),
])
def test_an_option_that_does_not_exist_is_one_line_with_the_nearest_and_the_others(tmp_path, args, says):
    """Hydra's message: the options one per line, then its config search path (13 lines, exit 1)."""
    r = run_app("inspect", tmp_path, *args)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith(says), r.stderr
    assert list(tmp_path.iterdir()) == []


def test_an_option_a_config_files_defaults_asks_for_is_named_with_the_file(tmp_path):
    from hexdesign.checked_config import app_config

    (tmp_path / "task").mkdir()
    (tmp_path / "task" / "mine.yaml").write_text("defaults:\n  - task_bb\n  - _self_\n")
    with pytest.raises(ConfigError) as e:
        app_config("evaluate", [f"hydra.searchpath=[file://{tmp_path}]", "task=mine"])
    assert str(e.value).startswith("task: no option 'task_bb' (did you mean task_b?) (asked for in task/mine.yaml): the task options are ")


@pytest.mark.parametrize("body", ["# @package _global_\ndefaults:\n  - override /design: planr\n  - _self_\n",
                                  "# @package _global_\ndefaults:\n  - /design@design: planr\n  - _self_\n"])
def test_an_option_an_experiment_files_override_asks_for_is_named_with_the_file(tmp_path, body):
    """Hydra names the app ("In 'optimize': Could not find 'design/planr'"): the user's file that asks went unnamed."""
    from hexdesign.checked_config import app_config

    (tmp_path / "experiment").mkdir()
    (tmp_path / "experiment" / "mine.yaml").write_text(body)
    says = "design: no option 'planr' (did you mean planar?) (asked for in experiment/mine.yaml): the design options are "
    with pytest.raises(ConfigError) as e:
        app_config("optimize", [f"hydra.searchpath=[file://{tmp_path}]", "experiment=mine"])
    assert str(e.value).startswith(says), str(e.value)
    run = tmp_path / "run"
    run.mkdir()
    r = run_app("optimize", run, "--config-dir", str(tmp_path), "experiment=mine")
    assert r.returncode == 2 and r.stderr.strip().startswith(f"error: {says}") and list(run.iterdir()) == [], r.stderr
    if "override" in body:  # asked for on the command line too: the command line is the one to fix
        with pytest.raises(ConfigError) as e:
            app_config("optimize", [f"hydra.searchpath=[file://{tmp_path}]", "experiment=mine", "design=planr"])
        assert "asked for in" not in str(e.value)


@pytest.mark.parametrize("app,given,field", [("evaluate", ["evaluation.seeds=-1"], "evaluation.seeds"),
                                              ("optimize", ["experiment=analytic", "optimizer.batch_size=0"], "optimizer.batch_size")])
def test_help_with_a_value_a_run_would_refuse_prints_the_page_then_why(tmp_path, app, given, field):
    """A value that composes but would be refused gets the same answer from --help as from a run (the device and
    the fields the page asks for excepted: `hexdesign-export --help` needs no run, tests/test_app_help.py)."""
    r = run_app(app, tmp_path, *given, "--help")
    assert r.returncode == 2 and f"hexdesign-{app}" in r.stdout and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith(f"error: {field}: "), r.stderr


def test_a_silent_mlflow_server_is_refused_before_any_training(tmp_path):
    r = run_app("evaluate", tmp_path, "design=planar", "evaluation=smoke", f"tracking.tracking_uri=http://127.0.0.1:{_closed_port()}")
    assert "does not answer" in refused_with_one_line(r, "tracking.tracking_uri")
    assert list(tmp_path.iterdir()) == []


def test_an_mlflow_server_is_probed_on_its_health_page(health_server):
    url, codes = health_server
    check_storage(url, "tracking.tracking_uri", database_only=True)  # answers 200
    codes[0] = 401  # behind a login: it answers, MLflow's client takes it from there
    check_storage(url, "tracking.tracking_uri", database_only=True)
    codes[0] = 503
    with pytest.raises(ConfigError, match="answers 503"):
        check_storage(url, "tracking.tracking_uri", database_only=True)
    with pytest.raises(ConfigError, match="does not answer"):
        check_storage(f"http://127.0.0.1:{_closed_port()}", "tracking.tracking_uri", database_only=True, timeout_s=2)


def test_a_storage_only_read_must_exist_and_one_to_create_needs_a_folder(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        check_storage(f"sqlite:///{tmp_path}/none.db", "compare.optimized.storage", must_exist=True)
    check_storage(f"sqlite:///{tmp_path}/new/deeper/study.db", "optimizer.storage")  # optuna creates it and its folders
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ConfigError, match="is a file, not a folder"):
        check_storage(f"sqlite:///{tmp_path}/afile/study.db", "optimizer.storage")
    with pytest.raises(ConfigError, match="is a file, not a folder"):
        check_storage(f"sqlite:///{tmp_path}/afile/m.db", "tracking.tracking_uri", database_only=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


@pytest.mark.parametrize("empty_files", [False, True])
def test_lookups_in_a_store_that_is_not_there_create_nothing(tmp_path, empty_files):
    """A policy by MLflow run id, a comparison's study, a migration's source: MLflow and optuna would each create the
    missing database (and its tables) before finding nothing in it; a 0-byte file (`: > study.db`) they filled
    with 100 kB to 1 MB of tables."""
    from hexdesign.optimize.migrate import migrate_legacy_study
    from hexdesign.sim2real.export import load_policy_state
    from hexdesign.studies.compare_config import OptimizedDesign
    from hexdesign.studies.compare_designs import optimized_xi

    for name in ("mlflow.db", "study.db", "old.db") if empty_files else ():
        (tmp_path / name).write_bytes(b"")
    with pytest.raises(ConfigError) as e:
        load_policy_state("abc123", f"sqlite:///{tmp_path}/mlflow.db", field="policy")
    assert e.value.field == "tracking_uri"
    with pytest.raises(ConfigError) as e:
        optimized_xi(OptimizedDesign(study="s", storage=f"sqlite:///{tmp_path}/study.db"))
    assert e.value.field == "compare.optimized.storage"
    with pytest.raises(ConfigError) as e:
        migrate_legacy_study(f"sqlite:///{tmp_path}/old.db", "s", f"sqlite:///{tmp_path}/new.db")
    assert e.value.field == "--storage"
    assert sorted((p.name, p.stat().st_size) for p in tmp_path.iterdir()) == ([("mlflow.db", 0), ("old.db", 0), ("study.db", 0)]
                                                                               if empty_files else [])


def test_a_typo_without_plus_is_our_one_line_with_the_nearest_field(tmp_path):
    """Hydra alone says `Could not override 'airframe.k_ff'. To append to your config use +airframe.k_ff=1` (exit 1)."""
    line = refused_with_one_line(run_app("evaluate", tmp_path, "evaluation=smoke", "airframe.k_ff=1"), "airframe.k_ff")
    assert "did you mean airframe.k_f?" in line and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("override,field,near", [("evaluation.seed=3", "evaluation.seed", "evaluation.seeds"),
                                                 ("sim.fast_mat=true", "sim.fast_mat", "sim.fast_math"), ("nosuch=1", "nosuch", None)])
def test_hydras_refusal_of_a_missing_field_becomes_the_config_error_plus_gets(override, field, near):
    from hexdesign.checked_config import unknown_override

    err = unknown_override(composition_error("evaluate", [override]))
    assert err.field == field and (f"did you mean {near}?" in str(err) if near else "did you mean" not in str(err))
    assert unknown_override(composition_error("evaluate", ["design=nosuch"])) is None  # missing_option's


@pytest.mark.parametrize("app,override,says", [
    ("optimize", "optimizer.stages=[{name: s, kind: sobol, budget: 2},{name: r, kind: random, budget: 3, bogus: 1}]",
     "optimizer.stages[1].bogus: no such setting: StageConfig has budget,"),
    ("inspect", "task=task_b", "task: hexdesign-inspect has no task group to choose an option of (it uses design, airframe;"),
])
def test_a_key_inside_a_list_entry_or_a_group_the_app_lacks_is_named_where_it_is(app, override, says):
    """Hydra names the bad key of a list entry without the list (`bogus`), and offers `+task=task_b` for a group the
    app does not use, which fails next with another message (a newcomer's audit)."""
    from hexdesign.checked_config import unknown_override

    error = composition_error(app, ([] if app != "optimize" else ["experiment=analytic"]) + [override])
    assert str(unknown_override(error, app)).startswith(says)


@pytest.mark.parametrize("app,override,says", [
    ("optimize", "stop_after_s=abc", "stop_after_s: must be a number, got 'abc'"),
    ("optimize", "optimizer.batch_size=1.5", "optimizer.batch_size: must be an integer, got '1.5'"),
    ("optimize", "optimizer.feasible_only=maybe", "optimizer.feasible_only: must be true or false, got 'maybe'"),
    ("optimize", "optimizer.stages=3", "optimizer.stages: must be a list, got '3'"),
    ("evaluate", "evaluation.seeds={a: 1}", "evaluation.seeds: must be an integer, got '{a: 1}'"),
    ("evaluate", "sim.dt_s=[1]", "sim.dt_s: must be a number, got '[1]'"),
    ("evaluate", "evaluation.epochs=[1,a]", "evaluation.epochs[1]: must be an integer, got 'a'"),  # the element, named
    ("optimize", "stop_after_s=null", "stop_after_s: must not be null, got 'null'"),
    ("optimize", "optimizer.stages=[{name: s, kind: sobol, budget: 2},{name: r, kind: random, budget: x}]",
     "optimizer.stages[1].budget: must be an integer, got 'x'"),  # OmegaConf names `budget` alone
    ("optimize", "optimizer.stages=[{name:s,kind:sobol,budget:2},{name:r,kind:random,budget:x}]",  # as a sweep's job has it
     "optimizer.stages[1].budget: must be an integer, got 'x'"),
    ("optimize", "optimizer.stages=[{name: s, kind: sobol, budget: 2},{name: r, kind: random, budget: null}]",
     "optimizer.stages[1].budget: must not be null, got 'null'"),
    ("optimize", "optimizer.stages=[{name: s, kind: sobol, budget: 2},{name: r, kind: random, budget: 1e3}]",
     "optimizer.stages[1].budget: must be an integer, got '1e3'"),  # as typed, not as Hydra read it (1000.0)
    ("evaluate", "evaluation.epochs=[1,2.50]", "evaluation.epochs[1]: must be an integer, got '2.5'"),  # no key to find it by
    ("optimize", "optimizer.stages.0.budget=x", "optimizer.stages[0].budget: must be an integer, got 'x'"),
    ("optimize", "evaluation.epochs=[1,null]", "evaluation.epochs[1]: must not be null, got 'null'"),
    ("optimize", "airframe.mass_override=3", "airframe.mass_override: must be a mapping, got '3'"),
    ("optimize", "sim.drag=[1,2]", "sim.drag: must be a mapping, got '[1,2]'"),
    ("optimize", "optimizer.stages={name: s}", "optimizer.stages: must be a list, got '{name: s}'"),
    ("optimize", "optimizer.study_name=[1,2]", "optimizer.study_name: must be a string, got '[1,2]'"),
])
def test_a_value_of_the_wrong_type_is_one_line_naming_field_type_and_value(app, override, says):
    """Hydra alone prints "Error merging override ...", OmegaConf's reason, the key and the schema (five lines, exit 1)."""
    from hexdesign.checked_config import mistyped_override, unknown_override

    error = composition_error(app, [override])
    assert str(mistyped_override(error)) == says and unknown_override(error) is None
    assert mistyped_override(composition_error(app, ["design=nosuch"])) is None  # missing_option's


@pytest.mark.parametrize("args", [["experiment=analytic", "stop_after_s=abc"], ["-m", "experiment=analytic", "stop_after_s=1,abc"]])
def test_the_app_refuses_a_mistyped_value_before_writing_anything_single_run_or_sweep(tmp_path, args):
    """A sweep composes each job before launching any: Hydra's callback would warn about its failure and go on to
    write multirun.yaml, then fail on the job (the sweep's refusal also names the job)."""
    line = refused_with_one_line(run_app("optimize", tmp_path, *args), "stop_after_s")
    assert "must be a number, got 'abc'" in line and list(tmp_path.iterdir()) == []
    assert ("(job 1: stop_after_s=abc); nothing was launched" in line) == ("-m" in args)


def test_an_interpolation_that_resolves_to_the_wrong_type_is_a_config_error_naming_the_field():
    """`stop_after_s=${oc.env:HOME}` composes (interpolations resolve late); OmegaConf.to_object then raised."""
    from hexdesign.checked_config import app_config

    with pytest.raises(ConfigError) as e:
        app_config("optimize", ["experiment=analytic", "stop_after_s=${oc.env:HOME}"])
    assert e.value.field == "stop_after_s" and "could not be converted to Float" in str(e.value)
    with pytest.raises(ConfigError) as e:
        app_config("optimize", ["experiment=analytic", "optimizer.study_name=${nosuch}"])
    assert e.value.field == "optimizer.study_name" and "its interpolation cannot be used" in str(e.value)


@pytest.mark.parametrize("override,says", [
    ("design.pairs=[{r_m: [0.1, 0.2]},{r_m: [0.1, x]}]", "design.pairs[1].r_m[1]: must be a number, got 'x'"),
    ("design.pairs=[{r_m: [0.1, y]},{r_m: [0.1, x]}]", "design.pairs[0].r_m[1]: must be a number, got 'y'"),
])
def test_an_element_of_a_list_inside_a_list_entry_names_the_entry(override, says):
    """OmegaConf names `r_m[1]`: the entry's index was lost (`design.pairs.r_m[1]`)."""
    from hexdesign.checked_config import mistyped_override

    assert str(mistyped_override(composition_error("optimize", ["experiment=analytic", override]))) == says


@pytest.mark.parametrize("override,says", [("design.xi=[[1],2]", "design.xi[0]: must be a number, got [1]"),
                                            ("evaluation.epochs=[1,[2]]", "evaluation.epochs[1]: must be an integer, got [2]"),
                                            ("sim.drag.linear_n_s_per_m=[0,0,[1]]", "sim.drag.linear_n_s_per_m[2]: must be a number, got [1]")])
def test_a_list_inside_a_list_of_numbers_is_refused_as_its_element(override, says):
    """OmegaConf lets `[[1],2]` into a List[float]: numpy raised deep inside (a traceback; in a sweep, after launching)."""
    from hexdesign.checked_config import app_config

    with pytest.raises(ConfigError) as e:
        app_config("optimize", ["experiment=analytic", override])
    assert str(e.value) == says


@pytest.mark.parametrize("override,says", [
    ("optimizer.feasible_only=2", "optimizer.feasible_only: must be true or false, got 2"),
    ("sim.cuda_graph=-1", "sim.cuda_graph: must be true or false, got -1"),
    ("optimizer.stages=[{name: s, kind: sobol, budget: 2},{name: b, kind: tpe, budget: 3, pruned_in_model: 7}]",
     "optimizer.stages[1].pruned_in_model: must be true or false, got 7"),
    ("optimizer.stages.0.pruned_in_model=3", "optimizer.stages[0].pruned_in_model: must be true or false, got 3"),
])
def test_a_number_given_for_a_true_or_false_field_is_refused(override, says):
    """OmegaConf turns any number into a bool (2 -> true): a typo of another field's value ran as `true`."""
    from hexdesign.checked_config import app_config

    with pytest.raises(ConfigError) as e:
        app_config("optimize", ["experiment=analytic", override])
    assert str(e.value) == says


def test_zero_and_one_stay_false_and_true_and_a_number_field_takes_any_number():
    from hexdesign.checked_config import app_config

    cfg = app_config("optimize", ["experiment=analytic", "optimizer.feasible_only=0", "sim.cuda_graph=1", "stop_after_s=2"])
    assert cfg.optimizer.feasible_only is False and cfg.sim.cuda_graph is True and cfg.stop_after_s == 2


@pytest.mark.parametrize("value,says", [("1e39", "must be at most 31,622,400 (a year; 0 means no time budget), got 1e+39"),
                                        ("-1", "must be >= 0, got -1.0")])
def test_a_time_budget_out_of_range_says_what_a_budget_takes(value, says):
    """1e39 was refused as beyond float32, "what the simulator computes in": a wall-clock budget is not simulated."""
    from hexdesign.checked_config import app_config

    with pytest.raises(ConfigError) as e:
        app_config("optimize", ["experiment=analytic", f"stop_after_s={value}"])
    assert str(e.value) == f"stop_after_s: {says}"


@pytest.mark.parametrize("app,override,says", [
    ("compare", "sim.device=cpu", "sim.device: no such setting (did you mean compare.sim.device?): hexdesign-compare's config has compare"),
    ("compare", "bogus=1", "bogus: no such setting: hexdesign-compare's config has compare"),
])
def test_a_field_given_at_the_top_of_an_app_whose_fields_sit_under_a_preset_is_pointed_there(app, override, says):
    """`hexdesign-compare sim.device=cpu` said `sim.device.sim: no such setting: dict has compare`."""
    from hexdesign.checked_config import unknown_override

    assert str(unknown_override(composition_error(app, [override]), app)) == says


@pytest.mark.parametrize("args,field,says", [(["design=5"], "design", "choose one of the design options"),
                                             (["--help", "stop_after_s=abc"], "stop_after_s", "must be a number, got 'abc'")])
def test_a_group_given_a_number_and_help_with_a_mistyped_value_are_one_line(tmp_path, args, field, says):
    """Hydra fails on `design=5` with a traceback ("Config group override must be a string"); `--help` with a mistyped
    value printed Hydra's composition error, whole override first."""
    app = "inspect" if args[0] == "design=5" else "optimize"
    r = run_app(app, tmp_path, *args)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"error: {field}: {says}"), r.stderr[-2000:]
    assert list(tmp_path.iterdir()) == []


def test_a_baseline_asked_for_at_arms_too_short_for_its_propellers_says_what_it_got(design_of, constants, caplog):
    """0.01 m arms put the planar hexarotor's propellers over each other: the repair pushes them out, and says so."""
    import logging

    import numpy as np

    from hexdesign.design.build import build_airframe

    with caplog.at_level(logging.WARNING):
        short = build_airframe(design_of("planar", "design.arm_length_m=0.01"), constants)
        matched = build_airframe(design_of("planar", "design.arm_length_m=0.12"), constants)
    said = [r.getMessage() for r in caplog.records if "design.arm_length_m" in r.getMessage()]
    assert len(said) == 1 and "0.01" in said[0] and f"{np.mean(short.arm_lengths):.4f} m" in said[0]
    assert np.mean(short.arm_lengths) > 0.03 and np.mean(matched.arm_lengths) == pytest.approx(0.12, abs=5e-4)


@pytest.mark.parametrize("overrides,warned", [([], True), (["evaluation=quick"], True), (["evaluation=smoke"], False),
                                              (["evaluation=paper", "ppo.envs_per_seed=64", "ppo.minibatch_size=1024"], False)])
def test_the_papers_protocol_on_the_cpu_is_said_before_it_starts(overrides, warned, caplog):
    """`hexdesign-evaluate design=planar` alone is the paper's protocol on the CPU: days on 2 cores, so it says so."""
    import logging

    from hexdesign.checked_config import app_config
    from hexdesign.evaluation.single import warn_if_days_on_the_cpu

    with caplog.at_level(logging.WARNING):
        warn_if_days_on_the_cpu(app_config("evaluate", overrides))
    said = [r.getMessage() for r in caplog.records if "on the CPU" in r.getMessage()]
    assert bool(said) == warned and (not said or "evaluation=smoke" in said[0])


def test_a_study_of_the_papers_protocol_on_the_cpu_says_so_before_its_first_design(tmp_path, monkeypatch, caplog):
    """`hexdesign-optimize experiment=smoke evaluation=paper` on the CPU: the same warning as hexdesign-evaluate gives,
    with the number of designs, before anything trains (found silent by a newcomer's audit)."""
    import logging

    import hexdesign.optimize.run as run
    from hexdesign.checked_config import app_config

    cfg = app_config("optimize", ["experiment=smoke", "evaluation=paper", "tracking=none", f"optimizer.storage=sqlite:///{tmp_path}/s.db"])

    def stop(*a, **k):
        raise RuntimeError("stopped before the first design")

    monkeypatch.setattr(run, "make_objective", stop)
    with caplog.at_level(logging.WARNING), pytest.raises(RuntimeError, match="stopped before"):
        run.run_study(cfg, tmp_path / "run")
    said = [r.getMessage() for r in caplog.records if "on the CPU" in r.getMessage()]
    budget = sum(s.budget for s in cfg.optimizer.stages)
    assert len(said) == 1 and f"for each of up to {budget:,} designs" in said[0] and "evaluation=paper" in said[0]


@pytest.mark.parametrize("extra,warned", [([], True), (["tracking=mlflow"], False)])
def test_a_tracking_store_given_to_a_preset_that_tracks_nothing_is_said(tmp_path, extra, warned):
    """experiment=analytic chooses tracking=none: a store given on the command line would be silently unused."""
    r = run_app("optimize", tmp_path, "experiment=analytic", *extra, f"tracking.tracking_uri=sqlite:///{tmp_path}/m.db",
                f"optimizer.storage=sqlite:///{tmp_path}/s.db", "optimizer.stages=[{name: s, kind: sobol, budget: 1}]",
                f"hydra.run.dir={tmp_path}/run")
    assert r.returncode == 0, r.stderr[-2000:]
    said = [line for line in r.stderr.splitlines() if line.startswith("warning: tracking.tracking_uri given, but tracking is off")]
    assert len(said) == int(warned) and (tmp_path / "m.db").exists() == (not warned)


def test_a_list_element_is_set_by_the_name_the_refusals_give_it(tmp_path):
    """The refusals name `optimizer.stages[0].budget`; Hydra's grammar reads only `optimizer.stages.0.budget`, and the
    bracketed key a user copies from the message was a lexer traceback. Both forms are taken, by the apps and app_config."""
    from hexdesign.checked_config import app_config

    cfg = app_config("optimize", ["experiment=analytic", "optimizer.stages[0].budget=3", "design.pairs[1].r_m[0]=0.15"])
    assert cfg.optimizer.stages[0].budget == 3 and cfg.design.pairs[1].r_m[0] == 0.15
    line = refused_with_one_line(run_app("optimize", tmp_path, "experiment=analytic", "optimizer.stages[0].budget=abc"),
                                 "optimizer.stages[0].budget")
    assert "must be an integer, got 'abc'" in line and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("group,body,says", [
    ("task", "defaults:\n  - task_b\n  - _self_\ngate_sise_m: 2\n",
     "task.gate_sise_m: no such setting (did you mean task.gate_size_m?) in task/mine.yaml: TaskConfig has "),
    ("task", "defaults:\n  - task_b\n  - _self_\ngate_size_m: abc\n", "task.gate_size_m: must be a number, got 'abc' (in task/mine.yaml)"),
    ("optimizer", "defaults:\n  - /schema/optimizer/optimizer@_here_\n  - _self_\nstages:\n  - {name: s, kind: sobol, budgett: 2}\n",
     "optimizer.stages[0].budgett: no such setting (did you mean optimizer.stages[0].budget?) in optimizer/mine.yaml: StageConfig has "),
    ("optimizer", "defaults:\n  - /schema/optimizer/optimizer@_here_\n  - _self_\nstages:\n  - {name: s, kind: sobol, budget: 2}\n"
                  "  - {name: t, kind: tpe, budget: ten}\n", "optimizer.stages[1].budget: must be an integer, got 'ten' (in optimizer/mine.yaml)"),
])
def test_a_mistake_inside_a_users_config_file_is_one_line_naming_the_file(tmp_path, group, body, says):
    """Hydra's message: "In 'task/mine': ConfigKeyError raised while composing config:" and four lines of OmegaConf's,
    exit 1, no nearest field; app_config raised Hydra's ConfigCompositionException, not the ConfigError it promises."""
    from hexdesign.checked_config import app_config

    (tmp_path / group).mkdir()
    (tmp_path / group / "mine.yaml").write_text(body)
    with pytest.raises(ConfigError) as e:
        app_config("optimize", ["experiment=analytic", f"hydra.searchpath=[file://{tmp_path}]", f"{group}=mine"])
    assert str(e.value).startswith(says), str(e.value)
    run = tmp_path / "run"
    run.mkdir()
    line = refused_with_one_line(run_app("optimize", run, "--config-dir", str(tmp_path), "experiment=analytic", f"{group}=mine"),
                                 says.split(":")[0])
    assert line.startswith(f"error: {says}") and list(run.iterdir()) == []


@pytest.mark.parametrize("override,says", [
    ("design.pairs[5].r_m[0]=0.15", "design.pairs[5]: no such element: design.pairs has 3 (from [0] to [2])"),
    ("design.pairs[1].r_mm=0.15", "design.pairs[1].r_mm: no such setting (did you mean design.pairs[1].r_m?): MotorBounds has "),
    ("optimizer.stages.0.budgett=3", "optimizer.stages[0].budgett: no such setting (did you mean optimizer.stages[0].budget?)"),
])
def test_an_indexed_field_that_does_not_exist_is_named_as_given(override, says):
    """The bracketed names read as Hydra's dotted ones were garbled in the refusal (`design.pairs.1.r_mm.design.pairs[1].r_mm`)."""
    from hexdesign.checked_config import app_config

    with pytest.raises(ConfigError) as e:
        app_config("optimize", ["experiment=analytic", override])
    assert str(e.value).startswith(says), str(e.value)


@pytest.mark.parametrize("override,says", [
    ("~optimizer.stages[2]", "error: optimizer.stages[2]: a list element cannot be removed on the command line; give the list whole"),
    ("design.pairs[-1].r_m=[0,1]", "error: design.pairs[-1].r_m: a list element is named by its index, from 0 (e.g. [0]), got [-1]"),
])
def test_an_index_hydra_cannot_read_is_one_line(tmp_path, override, says):
    """OmegaConf's TypeError and Hydra's lexer traceback (exit 1)."""
    r = run_app("optimize", tmp_path, "experiment=analytic", override)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith(says), r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args,says", [
    (["--config-dir", "nope", "design=planar"], "error: --config-dir: '{cwd}/nope' is not a folder"),
    (["-m", "design=planar,franchi", "--cfg", "job"], "error: --cfg: Hydra shows one run's config, not a sweep's; drop -m"),
])
def test_a_flag_hydra_cannot_use_is_one_line(tmp_path, args, says):
    """Hydra's "Additional config directory ... not found" (exit 1) and its ValueError traceback for -m with --cfg."""
    r = run_app("inspect", tmp_path, *args)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith(says.format(cwd=tmp_path)), r.stderr
    assert list(tmp_path.iterdir()) == []


def test_help_of_a_sweep_and_of_a_bare_search_path(tmp_path):
    """`-m design=planar,franchi --help` exited 2 ("Ambiguous value ... add --multirun"); `hydra.searchpath=[<folder>]`
    without file://, which a run takes, listed none of the folder's options."""
    (tmp_path / "evaluation").mkdir()
    (tmp_path / "evaluation" / "mine.yaml").write_text("defaults:\n  - smoke\n  - _self_\nseeds: 1\n")
    swept = run_app("evaluate", tmp_path, "-m", "design=planar,franchi", "--help")
    assert swept.returncode == 0 and swept.stdout.startswith("hexdesign-evaluate"), swept.stderr
    bare = run_app("evaluate", tmp_path, f"hydra.searchpath=[{tmp_path}]", "--help")
    assert bare.returncode == 0 and re.search(r"^  evaluation: .*\bmine\b", bare.stdout, re.M), bare.stdout


@pytest.mark.parametrize("swept,says", [
    (["design=planar,planr"], "error: design: no option 'planr' (did you mean planar?): the design options are "),
    (["evaluation.seeds=8,-1", "design=planar,franchi"], "error: evaluation.seeds: "),
    (["evaluation.seeds=4,5", "design=planar,franchi"], "error: evaluation.keep: "),
])
def test_help_of_a_sweep_with_a_job_a_run_refuses_prints_the_page_then_that_job(tmp_path, swept, says):
    """The page leaves the swept values out, so `-m design=planar,planr --help` said nothing of the job the sweep
    refuses at launch; now the page, then the line a run stops with, naming the job, exit 2."""
    r = run_app("evaluate", tmp_path, "-m", *swept, "--help")
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and r.stdout.startswith("hexdesign-evaluate") and len(lines) == 1, r.stderr
    assert lines[0].startswith(says) and re.search(r" \((job \d+: [^)]*(planr|seeds=-1)[^)]*|all 4 jobs of the sweep)\)$", lines[0]), lines[0]
    run = run_app("evaluate", tmp_path, "-m", *swept, "hydra.sweep.dir=sweep")  # the same line as the sweep's own
    assert run.returncode == 2 and run.stderr.strip() == f"{lines[0]}; nothing was launched", run.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("body,says", [
    ("feasible_only: 2\nstages:\n  - {name: s, kind: sobol, budget: 2}\n", "optimizer.feasible_only: must be true or false, got 2"),
    ("stages:\n  - {name: s, kind: sobol, budget: 2, pruned_in_model: 3}\n", "optimizer.stages[0].pruned_in_model: must be true or false, got 3"),
])
def test_a_number_for_a_true_or_false_field_in_a_users_file_is_refused_naming_the_file(tmp_path, body, says):
    """The command line's check (above) did not see a file's value: OmegaConf had made it true while merging."""
    from hexdesign.checked_config import app_config

    (tmp_path / "optimizer").mkdir()
    (tmp_path / "optimizer" / "mine.yaml").write_text("defaults:\n  - /schema/optimizer/optimizer@_here_\n  - _self_\n" + body)
    with pytest.raises(ConfigError) as e:
        app_config("optimize", ["experiment=analytic", f"hydra.searchpath=[file://{tmp_path}]", "optimizer=mine"])
    assert str(e.value) == f"{says} (in optimizer/mine.yaml)"
    run = tmp_path / "run"
    run.mkdir()
    line = refused_with_one_line(run_app("optimize", run, "--config-dir", str(tmp_path), "experiment=analytic", "optimizer=mine"),
                                 says.split(":")[0])
    assert line == f"error: {says} (in optimizer/mine.yaml)" and list(run.iterdir()) == []


def test_a_files_bool_number_is_refused_through_hydra_searchpath_and_help_and_a_command_line_value_replaces_it(tmp_path):
    """Hydra keeps `hydra.searchpath=` among its own overrides (hydra.overrides.hydra): a run with the folder there
    went ahead; `--help` said nothing; a command-line value that replaces the file's was refused for the file's."""
    (tmp_path / "experiment").mkdir()
    (tmp_path / "experiment" / "mine.yaml").write_text("# @package _global_\ndefaults:\n  - analytic\n  - _self_\n"
                                                       "optimizer:\n  feasible_only: 2\n  study_name: mine\n")
    says = "error: optimizer.feasible_only: must be true or false, got 2 (in experiment/mine.yaml)"
    run = tmp_path / "run"
    run.mkdir()
    for args in ([f"hydra.searchpath=[{tmp_path}]", "experiment=mine"], ["-cd", str(tmp_path), "experiment=mine", "--help"]):
        r = run_app("optimize", run, *args)
        assert r.returncode == 2 and r.stderr.strip().splitlines()[-1] == says, r.stderr[-2000:]
    assert list(run.iterdir()) == []
    from hexdesign.checked_config import app_config

    cfg = app_config("optimize", [f"hydra.searchpath=[{tmp_path}]", "experiment=mine", "optimizer.feasible_only=true"])
    assert cfg.optimizer.feasible_only is True


def test_a_file_that_is_not_yaml_is_one_line(tmp_path):
    """PyYAML's ParserError came up from inside Hydra's loader as a traceback."""
    (tmp_path / "design").mkdir()
    (tmp_path / "design" / "broken.yaml").write_text("defaults:\n  - /schema/design/baseline@_here_\n  - _self_\nname: [bad\n")
    run = tmp_path / "run"
    run.mkdir()
    line = refused_with_one_line(run_app("inspect", run, "--config-dir", str(tmp_path), "design=broken"), "design")
    assert "a config file is not valid YAML: " in line and "(the options chosen: design=broken)" in line and list(run.iterdir()) == []


def test_cfg_job_checks_the_settings_as_help_does(tmp_path):
    """`--cfg job` runs no callback of ours: `optimizer.feasible_only=2 --cfg job` printed `feasible_only: true`."""
    bad = run_app("optimize", tmp_path, "experiment=analytic", "optimizer.feasible_only=2", "--cfg", "job")
    assert bad.returncode == 2 and bad.stderr.strip() == "error: optimizer.feasible_only: must be true or false, got 2" and bad.stdout == ""
    good = run_app("evaluate", tmp_path, "sim.device=cuda", "--cfg", "job")  # a device this machine lacks is no config mistake
    assert good.returncode == 0 and "device: cuda" in good.stdout, good.stderr[-2000:]
    assert list(tmp_path.iterdir()) == []


def test_a_stages_step_size_is_checked_whatever_its_kind(tmp_path):
    """A newcomer's trial: `optimizer.stages.1.sigma0=nan` on the GP stage of experiment=analytic was accepted (sigma0 was
    checked on CMA-ES stages only). One line, exit code 2, no run folder and no study database."""
    line = refused_with_one_line(run_app("optimize", tmp_path, "experiment=analytic", "optimizer.stages.1.sigma0=nan",
                                         f"optimizer.storage=sqlite:///{tmp_path}/s.db"), "optimizer.stages[1].sigma0")
    assert line == "error: optimizer.stages[1].sigma0: must be finite, got nan" and list(tmp_path.iterdir()) == []


def test_a_study_name_that_no_folder_can_take_is_one_line(tmp_path):
    """`optimizer.study_name=a/b` was accepted, and its checkpoints went to <storage>-checkpoints/a/b/."""
    line = refused_with_one_line(run_app("optimize", tmp_path, "experiment=analytic", "optimizer.study_name=a/b",
                                         f"optimizer.storage=sqlite:///{tmp_path}/s.db"), "optimizer.study_name")
    assert line.endswith("without '/' (its checkpoints go to a folder of that name), got 'a/b'") and list(tmp_path.iterdir()) == []


def test_a_sensitivity_study_of_a_field_that_is_0_on_its_task_is_one_line(tmp_path):
    """A newcomer's trial: `compare.sensitivity.task=smoke` (no jumps: jump_probability 0) made '1.25x jump_probability'
    rows identical to the unscaled task's. Refused before any training: one line, exit code 2, nothing written."""
    line = refused_with_one_line(run_app("compare", tmp_path, "compare=smoke", "compare.sensitivity.task=smoke"), "compare.sensitivity.fields")
    assert "scaling jump_probability, jump_lateral_m measures nothing" in line and list(tmp_path.iterdir()) == []
