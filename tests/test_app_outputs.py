"""What the apps tell a user: every file written, modes like any other file, the study's result line
(best feasible design vs the reference), evaluation folders by trial, why a design cannot hover."""

import json
import os
import stat
import subprocess
import sys
from types import SimpleNamespace

import pytest
from optuna.trial import TrialState

from hexdesign.files import write_json, written_files
from hexdesign.optimize.history import history_frame, result_line
from hexdesign.optimize.study import StudyRunner
from tests.conftest import compose_obj

README_HEX15 = "design.xi=[0.5,0.5,0.5,0.5,0.5,0.2,0.5,0.5,0.6,0.1,0.7,0.3,0.5,0.4,0.9]"


def test_summary_json_gets_the_mode_open_would_give(tmp_path):
    old = os.umask(0o022)
    try:
        p = write_json(tmp_path / "summary.json", {"a": 1})
        (tmp_path / "other.txt").write_text("x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(p.stat().st_mode) == stat.S_IMODE((tmp_path / "other.txt").stat().st_mode) == 0o644


@pytest.mark.parametrize("failure", ["unserializable", "ctrl_c"])
def test_a_failed_json_write_leaves_the_old_file_and_no_temporary_one(tmp_path, monkeypatch, failure):
    """Written whole or not at all: a value JSON cannot hold, or Ctrl-C in the middle of json.dump, leaves the file
    as it was and no hidden `.summary.json.*` beside it (written_files does not list hidden files)."""
    write_json(tmp_path / "summary.json", {"a": 1})
    data = {"a": 2, "b": object()}
    if failure == "ctrl_c":
        def interrupted(*a, **k):
            a[1].write('{"a": 2,')
            raise KeyboardInterrupt
        monkeypatch.setattr(json, "dump", interrupted)
        data = {"a": 2}
    with pytest.raises(KeyboardInterrupt if failure == "ctrl_c" else TypeError):
        write_json(tmp_path / "summary.json", data)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
    assert json.loads((tmp_path / "summary.json").read_text()) == {"a": 1}


def test_written_files_lists_every_file_and_summarises_deep_folders(tmp_path):
    for rel in ["summary.json", "figures/bars.png", "evaluations/trial-0001/summary.json", "evaluations/trial-0001/render.png",
                ".hydra/config.yaml", "inspect.log"]:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x")
    assert written_files(tmp_path) == ["evaluations/trial-0001/ (2 files)", "figures/bars.png", "summary.json"]


def test_files_an_earlier_run_left_are_not_listed_as_written_now(tmp_path, capsys):
    """A comparison run again in a folder of another one listed the other's smoothing.csv and figures as written."""
    import os
    import time

    from hexdesign.files import print_written

    for rel in ["smoothing.csv", "figures/sensitivity.png", "evaluations/trial-0000/summary.json"]:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("old")
        os.utime(tmp_path / rel, (time.time() - 3600, time.time() - 3600))
    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "config.yaml").write_text("run: now")
    (tmp_path / "summary.json").write_text("new")
    (tmp_path / "figures" / "bars.png").write_text("new")
    print_written(tmp_path, ["MLflow run abc"])
    lines = capsys.readouterr().out.splitlines()
    assert lines == [f"wrote {tmp_path}/:", "  figures/bars.png", "  summary.json", "  MLflow run abc",
                     "  (left there by an earlier run in this folder, not written now: evaluations/trial-0000/ (1 files), "
                     "figures/sensitivity.png, smoothing.csv)"], lines


def trial(number, value, feasible):
    return SimpleNamespace(number=number, value=value, user_attrs={"feasible": feasible, "stage": "bo", "sampler": "s"},
                           datetime_complete=number, state=TrialState.COMPLETE)


def test_the_best_is_feasible_even_when_an_infeasible_zero_scores_higher():
    runner = SimpleNamespace(trials=lambda states=None: [trial(0, 0.0, False), trial(1, -40.0, True), trial(2, -12.3, True), trial(3, 0.0, False)])
    runner.feasible = lambda: StudyRunner.feasible(runner)
    best = StudyRunner.best(runner)
    assert best.number == 2
    assert result_line(best, -47.6, "planar") == "best -12.30 (trial 2, feasible) vs reference planar -47.60"
    hist = history_frame(runner)
    assert hist["best_so_far"].tolist()[1:] == [-40.0, -12.3, -12.3]  # an infeasible 0 never raises the curve
    none = SimpleNamespace(trials=lambda: [trial(0, 0.0, False)])
    none.feasible = lambda: StudyRunner.feasible(none)
    assert StudyRunner.best(none) is None and result_line(None, -47.6, "planar") == "no feasible design evaluated vs reference planar -47.60"


def test_evaluation_folders_take_the_name_the_study_gives(tmp_path):
    from hexdesign.evaluation.halving import AirframeEvaluator
    from hexdesign.optimize.airframe_objective import AirframeObjective

    cfg = compose_obj("optimize", ["experiment=smoke"])
    ev = AirframeEvaluator(cfg.task, cfg.motor, cfg.sim, cfg.ppo, cfg.evaluation)
    obj = AirframeObjective(cfg.design, cfg.airframe, ev, tmp_path, render=False)
    xi = [float(v) for v in README_HEX15.split("=[")[1].rstrip("]").split(",")]  # cannot hover: scored without training
    (o,) = obj.evaluate([xi], names=["trial-0007"])
    assert not o.feasible and (tmp_path / "trial-0007" / "summary.json").exists()
    (o,) = obj.evaluate([xi])  # the signature without names still works
    assert o.value == 0.0


def test_inspect_says_why_the_readme_example_cannot_hover_and_lists_its_files(tmp_path):
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.inspect", "design=hex15", README_HEX15, f"hydra.run.dir={tmp_path}"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "hover feasible False" in r.stdout and "not hover feasible: " in r.stdout and "below T_min" in r.stdout
    assert [line.strip() for line in r.stdout.split("wrote")[1].splitlines()[1:]] == ["envelope.png", "render.png", "summary.json"]
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["hover_feasible"] is False and s["hover_infeasible_because"]


@pytest.mark.parametrize("name", ["planar", "franchi"])
def test_a_design_that_hovers_has_no_reasons(design_of, constants, name):
    from hexdesign.design.build import build_airframe
    from hexdesign.design.hover_diagnosis import hover_reasons

    assert hover_reasons(build_airframe(design_of(name), constants).airframe) == []


def test_weak_motors_are_named_above_their_limit(design_of, constants):
    from dataclasses import replace

    from hexdesign.design.build import build_airframe
    from hexdesign.design.hover_diagnosis import hover_reasons

    reasons = hover_reasons(build_airframe(design_of("planar"), replace(constants, k_f=constants.k_f / 100)).airframe)
    assert any("force z" in r for r in reasons) and any("above T_max" in r for r in reasons)


def test_a_study_keeps_its_evaluation_checkpoints_beside_its_sqlite_storage(tmp_path):
    """Every run of a study shares its storage: the checkpoints live beside it (one folder per study name);
    a storage without a file (PostgreSQL) keeps them in the run folder."""
    from hexdesign.optimize.objectives import checkpoint_dir, make_objective

    cfg = compose_obj("optimize", ["experiment=smoke", f"optimizer.storage=sqlite:///{tmp_path}/db/smoke.db", "optimizer.study_name=s1"])
    assert make_objective(cfg, tmp_path / "run").checkpoint_dir == tmp_path / "db" / "smoke-checkpoints" / "s1"
    pg = compose_obj("optimize", ["experiment=smoke", "optimizer.storage=postgresql+psycopg://u@h/db"])
    assert checkpoint_dir(pg.optimizer, tmp_path / "run") == tmp_path / "run" / "evaluations" / "checkpoints"


def _tree(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("sweep", [False, True])
def test_a_folder_of_another_apps_run_is_refused_and_left_as_it_was(tmp_path, sweep):
    """hexdesign-inspect's folder given to hexdesign-evaluate: Hydra replaced inspect's .hydra/ (the record a report
    reads a run's settings from) and the two runs' files mixed. Refused in one line, every file as it was; inspect
    itself again in its folder runs (its rerun replaces its own files)."""
    def app(name, *args):
        where = ["-m", f"hydra.sweep.dir={tmp_path}"] if sweep else [f"hydra.run.dir={tmp_path}"]
        return subprocess.run([sys.executable, "-m", f"hexdesign.apps.{name}", *where, "design=planar", *args],
                              capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})

    assert app("inspect").returncode == 0
    before = _tree(tmp_path)
    r = app("evaluate", "evaluation=smoke")
    field, record = ("hydra.sweep.dir", "multirun.yaml") if sweep else ("hydra.run.dir", ".hydra/hydra.yaml")
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        f"error: {field}: {tmp_path} holds a hexdesign-inspect run ({record}); hexdesign-evaluate would replace its record "
        f"there: choose another folder (a subfolder, e.g. {tmp_path}/evaluate, is fine)"], r.stderr
    assert _tree(tmp_path) == before
    assert app("inspect").returncode == 0
