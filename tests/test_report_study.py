"""hexdesign-report of a design study alone: its result, cost, best evaluations and best design; bad folders refused."""

import json
import math
import subprocess
import sys

import pandas as pd
import pytest

from hexdesign.studies.study_page import leaders


@pytest.fixture(scope="module")
def study_run(tmp_path_factory):
    """An analytic study's run folder, its best trial's folder filled as an airframe study fills it (the franchi
    hexarotor inspected: summary.json with its motors, render.png, envelope.png)."""
    from hexdesign.checked_config import app_config
    from hexdesign.design.inspection import inspect_airframe
    from hexdesign.optimize.run import run_study

    tmp = tmp_path_factory.mktemp("study")
    res = run_study(app_config("optimize", ["experiment=analytic", "tracking=none", f"optimizer.storage=sqlite:///{tmp}/s.db",
                                            "optimizer.stages=[{name: sobol, kind: sobol, budget: 14}]"]), tmp / "run")
    inspected = inspect_airframe(app_config("inspect", ["design=franchi"]), tmp / "run" / "evaluations" / f"trial-{res.summary['best_trial']:04d}")
    assert res.summary["objective"] == "analytic"
    summary = {**res.summary, "objective": "airframe"}  # its page as an airframe study's: the objective that fills trial folders
    (tmp / "run" / "summary.json").write_text(json.dumps(summary))
    return tmp / "run", summary, inspected


def _md_table(md: str, heading: str) -> pd.DataFrame:
    """The first Markdown table after a heading of report.md (numbers as numbers)."""
    lines = md.split(heading, 1)[1].splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("|"))
    rows = [ln for ln in lines[start:] if ln.startswith("|")][: next((i for i, ln in enumerate(lines[start:]) if not ln.startswith("|")), None)]
    cells = [[c.strip() for c in ln.strip("|").split("|")] for ln in rows]
    df = pd.DataFrame(cells[2:], columns=cells[0])
    for c in df:
        try:
            df[c] = pd.to_numeric(df[c])
        except ValueError:
            pass
    return df


def _report(*overrides, cwd=None):
    return subprocess.run([sys.executable, "-m", "hexdesign.apps.report", *overrides], capture_output=True, text=True, timeout=300, cwd=cwd)


def test_a_studys_page_holds_its_result_its_best_evaluations_and_its_best_design(study_run, tmp_path):
    run, summary, inspected = study_run
    r = _report(f"study_dir={run}", f"hydra.run.dir={tmp_path}/rep")
    assert r.returncode == 0, r.stderr[-2000:]
    page, md = (tmp_path / "rep" / "report.html").read_text(), (tmp_path / "rep" / "report.md").read_text()
    assert f"best {summary['best_task_performance']:.2f} (trial {summary['best_trial']}, feasible)" in page
    assert "cost: 1 run(s)" in page and "s on cpu" in page and f"torch {summary['software']['torch']}" in page
    # the best evaluations: the 10 best of 14, best first, as history.csv has them
    hist = pd.read_csv(run / "history.csv")
    table = _md_table(md, "### Best evaluations")
    assert len(table) == 10 and list(table["trial"]) == list(hist.sort_values("task_performance", ascending=False)["trial"][:10])
    assert table["trial"][0] == summary["best_trial"]
    # the best design: its poses against MotorLayout.to_angles (another implementation), in words, with its figures
    poses = _md_table(md, "### The best design")
    angles = inspected.built.airframe.layout.to_angles()
    assert list(poses["alpha_deg"]) == pytest.approx([math.degrees(a.alpha) for a in angles], abs=0.06)
    assert list(poses["r_m"]) == pytest.approx([a.r for a in angles], abs=1e-4)
    assert inspected.summary["thrust_directions"] in page
    assert page.count("<img") == 3 and "render.png" in page and "envelope.png" in page  # best so far, render, envelope
    assert "## Study" in md and "### The best design" in md and "## Comparison" not in md


def test_a_study_without_its_best_trials_folder_gets_a_page_without_the_design(study_run, tmp_path):
    """A trial evaluated by another worker keeps its files in that worker's run folder: the page says the rest."""
    run, summary, _ = study_run
    (tmp_path / "copy").mkdir()
    for f in ("summary.json", "history.csv", "best_so_far.png"):
        (tmp_path / "copy" / f).write_bytes((run / f).read_bytes())
    r = _report(f"study_dir={tmp_path}/copy", f"hydra.run.dir={tmp_path}/rep")
    assert r.returncode == 0, r.stderr[-2000:]
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "Best evaluations" in page and page.count("<img") == 1
    # said, not left out: where its files are, and the command that shows the design
    trial = f"evaluations/trial-{summary['best_trial']:04d}/"
    assert f"The best design (trial {summary['best_trial']})" in page and f"its folder {trial} is not in this run folder" in page
    assert "hexdesign-inspect design=hex15 design.xi=[" in page and "<table" in page.split("The best design")[0]
    assert "<table" not in page.split("The best design")[1]  # no poses table


def test_a_paused_studys_page_says_it_is_unfinished(study_run, tmp_path):
    """A study whose worker paused at its time budget (stop_after_s) is no result yet: its page says so first."""
    from hexdesign.studies.report import study_section

    run, summary, _ = study_run
    (tmp_path / "paused").mkdir()
    (tmp_path / "paused" / "summary.json").write_text(json.dumps({**summary, "paused": True}))
    (tmp_path / "paused" / "history.csv").write_bytes((run / "history.csv").read_bytes())
    _, md = study_section(tmp_path / "paused")
    assert md[2].startswith("unfinished (paused at a worker's time budget; the same command resumes): study analytic: best")
    assert not any("unfinished" in line for line in study_section(run)[1])


def test_a_folder_that_is_no_study_is_refused_in_one_line_and_nothing_is_written(tmp_path):
    r = _report(f"study_dir={tmp_path}/nowhere", f"hydra.run.dir={tmp_path}/rep")
    assert r.returncode == 2 and r.stderr.strip().splitlines()[-1].startswith("error: study_dir: "), r.stderr[-2000:]
    assert f"{tmp_path}/nowhere does not exist: give a hexdesign-optimize run folder" in r.stderr and not (tmp_path / "rep").exists()
    (tmp_path / "empty").mkdir()
    r = _report(f"study_dir={tmp_path}/empty", f"hydra.run.dir={tmp_path}/rep")
    assert r.returncode == 2 and "is not a hexdesign-optimize run (no study summary.json there)" in r.stderr, r.stderr


@pytest.mark.parametrize("bad,field", [("study_dir={tmp}", "study_dir"), ("title=x", "compare_dir")])
def test_a_comparisons_folder_as_a_study_or_nothing_to_report_is_refused_by_name(tmp_path, bad, field):
    from hexdesign.checked_config import app_config
    from hexdesign.errors import ConfigError
    from hexdesign.studies.report_run import make_report

    (tmp_path / "summary.json").write_text(json.dumps({"name": "a comparison's summary, not a study's"}))
    with pytest.raises(ConfigError) as refused:
        make_report(app_config("report", [bad.format(tmp=tmp_path)]), tmp_path / "rep")
    assert refused.value.field == field and not (tmp_path / "rep").exists()


def test_results_rank_before_pruned_and_infeasible_designs_whatever_their_value():
    h = pd.DataFrame({"trial": [0, 1, 2, 3, 4], "stage": "bo", "sampler": "s", "task_performance": [5.0, 50.0, 0.0, 7.0, 40.0],
                      "feasible": [True, True, False, True, True], "pruned": [False, True, False, False, False], "run_epochs": 1})
    top = leaders(h, n=4)
    assert list(top["trial"]) == [4, 3, 0, 1] and list(top["note"]) == ["", "", "", "stopped at a boundary"]
    assert list(leaders(h)["note"])[-1] == "cannot hover"


@pytest.mark.parametrize("damage,says", [
    (lambda d: (d / "summary.json").write_text((d / "summary.json").read_text()[:200]), "summary.json is not valid JSON"),
    (lambda d: (d / "history.csv").write_text("a,b\n1,2\n"), "history.csv lacks the columns trial, task_performance, feasible, pruned (it has a, b)"),
    (lambda d: (d / "history.csv").write_text(""), "history.csv is empty"),
    (lambda d: (d / "summary.json").write_text(json.dumps({**json.loads((d / "summary.json").read_text()), "best_trial": "x"})),
     "summary.json has best_trial 'x', not a trial number"),
])
def test_a_damaged_study_file_is_refused_by_name_before_anything_is_written(study_run, tmp_path, damage, says):
    """A truncated summary.json, a history.csv of other columns or none, a best_trial that is no number: each was a
    traceback from inside the page (JSONDecodeError, KeyError, EmptyDataError, ValueError), exit 1, .hydra left."""
    import shutil

    from hexdesign.checked_config import app_config
    from hexdesign.errors import ConfigError
    from hexdesign.studies.report_run import make_report

    run = tmp_path / "run"
    shutil.copytree(study_run[0], run)
    damage(run)
    with pytest.raises(ConfigError) as refused:
        make_report(app_config("report", [f"study_dir={run}"]), tmp_path / "rep")
    assert refused.value.field == "study_dir" and says in str(refused.value), str(refused.value)
    assert not (tmp_path / "rep").exists()
    if "not valid JSON" in says:  # the app: one line, exit 2, no run folder
        r = _report(f"study_dir={run}", f"hydra.run.dir={tmp_path}/rep2")
        assert r.returncode == 2 and r.stderr.strip().startswith("error: study_dir: ") and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not (tmp_path / "rep2").exists()


def test_a_comparison_folder_without_its_designs_is_refused_by_name(tmp_path):
    from hexdesign.checked_config import app_config
    from hexdesign.errors import ConfigError
    from hexdesign.studies.report_run import make_report

    (tmp_path / "cmp").mkdir()
    (tmp_path / "cmp" / "summary.csv").write_text("design,variant,train_task,eval_task,field,scale,median\nplanar,default,smoke,smoke,,1.0,3\n")
    with pytest.raises(ConfigError) as refused:
        make_report(app_config("report", [f"compare_dir={tmp_path}/cmp"]), tmp_path / "rep")
    assert refused.value.field == "compare_dir" and "has no designs.json" in str(refused.value)
    (tmp_path / "cmp" / "designs.json").write_text("{}")
    with pytest.raises(ConfigError) as refused:
        make_report(app_config("report", [f"compare_dir={tmp_path}/cmp"]), tmp_path / "rep")
    assert "designs.json lacks poses, optimized_xi, matched_arm_length_m" in str(refused.value)
    assert not (tmp_path / "rep").exists()


def test_a_trial_folder_of_another_study_is_not_shown_as_the_best_design(study_run, tmp_path):
    """A study run in a folder that held another's evaluations/: the page showed the other study's airframe as its best."""
    import shutil

    from hexdesign.studies.report import study_section

    run = tmp_path / "run"
    shutil.copytree(study_run[0], run)
    trial = run / "evaluations" / f"trial-{study_run[1]['best_trial']:04d}" / "summary.json"
    other = json.loads(trial.read_text())
    assert "The best design" in "\n".join(study_section(run)[1])  # the inspected franchi, no xi: shown
    trial.write_text(json.dumps({**other, "xi": [0.123] * len(study_run[1]["best_xi"])}))
    md = "\n".join(study_section(run)[1])
    assert "holds another study's design (its xi differs)" in md and "r_m" not in md  # said; no poses of the other one
    trial.write_text(json.dumps({**other, "xi": study_run[1]["best_xi"]}))
    assert "The best design" in "\n".join(study_section(run)[1])


def test_a_studys_page_says_what_it_measured(tmp_path):
    """The page named neither task, encoding, protocol, PPO preset nor stage budgets: its numbers could not be judged."""
    from omegaconf import OmegaConf

    from hexdesign.checked_config import app_config
    from hexdesign.studies.study_page import settings_sentence

    (tmp_path / ".hydra").mkdir()
    cfg = app_config("optimize", ["experiment=smoke"])
    OmegaConf.save(OmegaConf.structured(cfg), tmp_path / ".hydra" / "config.yaml")
    (tmp_path / ".hydra" / "hydra.yaml").write_text("hydra:\n  runtime:\n    choices:\n      ppo: default\n")
    said = settings_sentence(tmp_path)
    assert said.startswith("settings: objective airframe (each design trained and measured), task smoke, encoding hex15, "
                           "evaluation smoke_study (2 seeds, [150, 150] epochs per halving stage"), said
    assert "PPO default" in said and "stages: bo (gp, 3 designs), cmaes (cmaes, 2 designs); feasible_only true" in said, said
    assert settings_sentence(tmp_path / "none") is None


def test_the_markdown_reports_figures_are_found_from_its_own_folder(study_run, tmp_path):
    """report.md linked best_so_far.png and evaluations/... relative to the study's folder: broken in its own."""
    import re

    from hexdesign.checked_config import app_config
    from hexdesign.studies.report_run import make_report

    _, md = make_report(app_config("report", [f"study_dir={study_run[0]}"]), tmp_path / "rep")
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md.read_text())
    assert links and all((md.parent / link).is_file() for link in links), links


@pytest.mark.parametrize("overrides,says", [
    (["experiment=analytic"], "objective analytic (a stand-in formula of the design's xi, for tests of the optimizer: no airframe is "
                              "built, nothing is trained, so no task, evaluation protocol or PPO preset; 'cannot hover' here means "
                              "xi[0] below 0.05), encoding hex15; stages: sobol (sobol, 8 designs)"),
    (["experiment=analytic", "objective=fidelity"], "objective fidelity (the analytic stand-in read at halving boundaries, for tests "
                                                    "of multi-fidelity: no airframe is built, nothing is trained; read after [100, "
                                                    "100, 200] stand-in epochs with 2 stand-in seeds, so no task"),
])
def test_a_stand_in_objectives_settings_name_it_and_no_training(tmp_path, overrides, says):
    """A newcomer's trial: an experiment=analytic study's page said `task task_b, encoding hex15, evaluation quick (4 seeds,
    [1200] epochs ...), PPO default`, the groups' defaults, for a study that trained nothing."""
    from omegaconf import OmegaConf

    from hexdesign.checked_config import app_config
    from hexdesign.studies.study_page import settings_sentence

    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(OmegaConf.structured(app_config("optimize", overrides)), tmp_path / ".hydra" / "config.yaml")
    (tmp_path / ".hydra" / "hydra.yaml").write_text("hydra:\n  runtime:\n    choices:\n      ppo: default\n")
    said = settings_sentence(tmp_path)
    assert said.startswith("settings: " + says), said
    assert not any(w in said for w in ("task task_b", "evaluation quick", "PPO default", "sim.device")), said


def test_an_analytic_studys_page_names_its_objective_and_why_it_shows_no_airframe(tmp_path):
    """The app end to end: a real experiment=analytic run folder (.hydra/ and summary.json as the app writes them). Its
    page, HTML and Markdown, names the objective, describes no training, and says why the best design has no poses,
    render or envelope (the section was left out without a word) with the command that shows it."""
    from tests.test_validation_apps import run_app

    r = run_app("optimize", tmp_path, "experiment=analytic", f"hydra.run.dir={tmp_path}/run", f"optimizer.storage=sqlite:///{tmp_path}/s.db",
                "optimizer.stages=[{name: sobol, kind: sobol, budget: 6}]")
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["objective"] == "analytic" and summary["encoding"] == "hex15"
    r = _report(f"study_dir={tmp_path}/run", f"hydra.run.dir={tmp_path}/rep")
    assert r.returncode == 0, r.stderr[-2000:]
    xi = ",".join(f"{v:.6g}" for v in summary["best_xi"])
    for page in ((tmp_path / "rep" / "report.html").read_text(), (tmp_path / "rep" / "report.md").read_text()):
        assert "settings: objective analytic (a stand-in formula" in page and "so no task, evaluation protocol or PPO preset" in page
        assert not any(w in page for w in ("task task_b", "evaluation quick", "PPO default")), page
        assert f"The best design (trial {summary['best_trial']})" in page
        assert ("no poses, render or envelope: objective analytic builds no airframe (a formula of xi scored each design, nothing was "
                f"trained); to see it as an airframe: hexdesign-inspect design=hex15 design.xi=[{xi}]") in page
