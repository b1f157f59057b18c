"""An extension outside the package (tests/fixtures/extension, as README "Extending" walks through): a new
design encoding, task and optimizer stage, each a class and a YAML file, used by a study without any
change to hexdesign/."""

import json
import os
import subprocess
import sys
from pathlib import Path

import optuna
import pytest

EXTENSION = Path(__file__).parent / "fixtures" / "extension"
TINY = ["evaluation=smoke", "evaluation.seeds=1", "evaluation.epochs=[2]", "evaluation.keep=[1]", "evaluation.ranking_episodes=8",
        "evaluation.final_episodes=16", "ppo.envs_per_seed=32", "ppo.minibatch_size=128", "ppo.hidden=[16,16]"]


@pytest.mark.timeout(660)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_a_plugin_adds_an_encoding_a_task_and_a_stage_that_a_study_uses(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(EXTENSION), os.environ.get("PYTHONPATH", "")])}
    storage = f"sqlite:///{tmp_path}/study.db"
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.optimize", "design=spoke6", "task=slalom", "optimizer=halton",
                        "tracking=none", "reference_design=null", f"optimizer.storage={storage}", "optimizer.study_name=ext",
                        f"hydra.run.dir={tmp_path}/run", *TINY], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["n_evaluations"] == {"halton": 2, "bo": 1} and len(s["best_xi"]) == 6 and s["n_failed"] == 0
    trials = optuna.load_study(study_name="ext", storage=storage).get_trials()
    halton = [t for t in trials if t.user_attrs["stage"] == "halton" and not t.user_attrs.get("rejected")]  # feasible_only's
    assert [t.user_attrs["sampler"] for t in halton] == ["QMCSampler"] * 2 and all(t.state.name == "COMPLETE" for t in halton)
    rejected = [t for t in trials if t.user_attrs["stage"] == "halton" and t.user_attrs.get("rejected")]  # draws that cannot hover
    assert len(rejected) == s["n_rejected"]["halton"]
    evaluated = json.loads(next((tmp_path / "run" / "evaluations").glob("trial-*/summary.json")).read_text())
    assert len(evaluated["motors"]) == 6 and len(evaluated["xi"]) == 6
    config = (tmp_path / "run" / ".hydra" / "config.yaml").read_text()
    assert "swing_m: 0.4" in config and "kind: halton" in config


@pytest.mark.timeout(300)
def test_without_the_plugin_its_names_are_refused_with_the_choices(tmp_path):
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.optimize", "experiment=analytic",
                        "optimizer.stages=[{name: h, kind: halton, budget: 2}]", f"hydra.run.dir={tmp_path}/run"],
                       capture_output=True, text=True, timeout=240)
    assert r.returncode == 2 and "optimizer.stages[0].kind: must be one of ['sobol', 'random', 'tpe', 'gp', 'cmaes'], got 'halton'" in r.stderr


@pytest.mark.timeout(300)
def test_the_example_task_derives_its_gates_from_its_own_field_and_refuses_a_contradicting_override():
    """What a lab copies must not silently drop a user's value: slalom's gates come from task.swing_m, and setting
    the derived fields too is refused by name (a newcomer's audit found them overwritten in __post_init__)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(EXTENSION), os.environ.get("PYTHONPATH", "")])}
    code = ("import sys; from hexdesign.checked_config import app_config; from hexdesign.errors import ConfigError\n"
            "print(app_config('evaluate', ['task=slalom', 'task.swing_m=0.2']).task.lateral_m)\n"
            "for bad in (['task.lateral_m=[0.1,0.2]'], ['task.jump_probability=0.5']):\n"
            "    try: app_config('evaluate', ['task=slalom', *bad]); print('accepted', bad)\n"
            "    except ConfigError as e: print(e)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=240)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.splitlines() == [
        "[-0.2, 0.2]",
        "task.lateral_m: slalom sets it from task.swing_m ([-0.4, 0.4]): give task.swing_m instead, got [0.1, 0.2]",
        "task.jump_probability: slalom gates never jump (use task=task_b for jumps), got 0.5"], r.stdout


@pytest.mark.timeout(300)
def test_a_lab_checks_every_option_of_its_config_folder_in_one_call(tmp_path):
    """The shipped configs are composed by tests/test_compose_all.py; a plugin's folder had nothing of the kind."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(EXTENSION), os.environ.get("PYTHONPATH", "")])}
    code = ("import hexdesign_example, json; from hexdesign.testing import check_every_option; "
            f"print(json.dumps(check_every_option({str(EXTENSION / 'hexdesign_example' / 'conf')!r})))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=240)
    assert r.returncode == 0 and json.loads(r.stdout) == {}, r.stderr[-2000:] + r.stdout
    from hexdesign.testing import check_every_option

    (tmp_path / "task").mkdir()
    (tmp_path / "task" / "good.yaml").write_text("defaults:\n  - task_b\n  - _self_\ngate_size_m: 2.0\n")
    (tmp_path / "task" / "typo.yaml").write_text("defaults:\n  - task_b\n  - _self_\ngate_sise_m: 2.0\n")
    (tmp_path / "task" / "bad.yaml").write_text("defaults:\n  - task_b\n  - _self_\ngate_size_m: -1\n")
    (tmp_path / "nogroup").mkdir()
    (tmp_path / "nogroup" / "x.yaml").write_text("a: 1\n")
    (tmp_path / "task" / "variants").mkdir()  # chosen as task=variants/wide
    (tmp_path / "task" / "variants" / "wide.yaml").write_text("defaults:\n  - /task/task_b@_here_\n  - _self_\ngate_sise_m: 3\n")
    (tmp_path / "task" / "empty.yaml").write_text("")  # TaskConfig's defaults: a task
    failed = check_every_option(tmp_path)
    assert sorted(failed) == ["nogroup=x", "task=bad", "task=typo", "task=variants/wide"], failed
    assert "in task/variants/wide.yaml" in failed["task=variants/wide"]
    assert failed["task=typo"].startswith("ConfigError: task.gate_sise_m: no such setting (did you mean task.gate_size_m?)")
    assert failed["task=bad"].startswith("ConfigError: task.gate_size_m: must be positive")
