"""A lab's plugin that breaks: one line naming it, not Hydra's traceback (even for `--help`) or its six-line warning
followed by an "unknown option" that blames the user's spelling. Found by a newcomer's audit."""

import os
import subprocess
import sys

import pytest


def _plugin(root, name, body):
    d = root / "hydra_plugins" / name
    d.mkdir(parents=True)
    (d / "__init__.py").write_text(body)
    return root


def _app(args, pythonpath, cwd):
    env = {**os.environ, "PYTHONPATH": f"{pythonpath}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run([sys.executable, "-m", "hexdesign.apps.inspect", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("args", [["--help"], ["design=planar", "hydra.run.dir=run"]])
def test_a_plugin_that_raises_while_loading_is_one_line_naming_it_and_exit_2(tmp_path, args):
    root = _plugin(tmp_path / "lab", "lab_stage", "from hexdesign.optimize.stages import STAGE_KINDS\n"
                                                   "STAGE_KINDS.register('gp', object())  # taken by the library\n")
    r = _app(args, root, tmp_path)
    assert r.returncode == 2, r.stderr
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith("error: plugin hydra_plugins.lab_stage failed to load: ValueError: optimizer stage kind 'gp' is registered already")
    assert "registry.py:" in lines[0] and r.stdout == ""
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("call", ["register('schema/task', 'task', Steep)", "register('schema/task', 'task.yaml', Steep)",
                                  "register('schema/task', 'task', TaskConfig(name='hacked'))"])
def test_a_plugin_that_takes_a_shipped_schemas_name_is_refused_not_silently_swapped_in(tmp_path, call):
    """Hydra's ConfigStore replaces a stored schema without a word: every shipped task took the lab's fields (or, for
    an instance of the same class, its defaults); `task.yaml` is the same name to it."""
    root = _plugin(tmp_path / "lab", "lab_task", "from dataclasses import dataclass\n"
                                                  "from hexdesign.config import register\nfrom hexdesign.sim.config import TaskConfig\n"
                                                  "@dataclass\nclass Steep(TaskConfig):\n    steep: float = 1.0\n"
                                                  f"{call}\n")
    r = _app(["design=planar", "hydra.run.dir=run"], root, tmp_path)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith("error: plugin hydra_plugins.lab_task failed to load: ValueError: schema 'schema/task/task' is "
                               "registered already (hexdesign.sim.config.TaskConfig)"), lines[0]
    assert not (tmp_path / "run").exists()


def test_a_plugin_that_cannot_be_imported_is_one_warning_line_and_the_app_goes_on(tmp_path):
    root = _plugin(tmp_path / "lab", "lab_design", "import no_such_module_of_the_lab  # noqa\n")
    r = _app(["--help"], root, tmp_path)
    assert r.returncode == 0, r.stderr
    warned = [line for line in r.stderr.splitlines() if line.strip()]
    assert warned == ["warning: plugin hydra_plugins.lab_design was not loaded (ModuleNotFoundError : No module named "
                      "'no_such_module_of_the_lab'); the options it adds are missing"], r.stderr
    assert "hexdesign-inspect" in r.stdout


class _Misbehaving:
    """An optuna sampler of a lab's stage kind that goes wrong in one of the ways a plugin's first version does."""

    def __init__(self, mode):
        import optuna

        class Sampler(optuna.samplers.RandomSampler):
            def infer_relative_search_space(self, study, trial):  # a model sampler: all of x00..x02 at once
                return {f"x{j:02d}": optuna.distributions.FloatDistribution(0.0, 1.0) for j in range(3)} if mode == "relative" else {}

            def sample_relative(self, study, trial, search_space):  # optuna drops a value outside its range silently
                return {name: 0.5 + 0.75 * (name == "x01") for name in search_space}

            def sample_independent(self, study, trial, name, distribution):
                if mode == "raise":
                    raise RuntimeError("my stage is broken")
                if mode in ("fixed", "relative"):
                    return super().sample_independent(study, trial, name, distribution)
                return {"outside": 1.7, "nan": float("nan"), "negative": -0.25}[mode]

        self.sampler_class = Sampler


@pytest.fixture
def misbehaving_kind():
    """A stage kind `lab_broken` registered for the test alone; its sampler misbehaves as `mode[0]` says."""
    from hexdesign.optimize.stages import STAGE_KINDS, StageKind

    mode = ["raise"]

    class Broken(StageKind):
        def sampler(self, stage, seed):
            return _Misbehaving(mode[0]).sampler_class(seed=seed)

    STAGE_KINDS.register("lab_broken", Broken())
    yield mode
    del STAGE_KINDS._entries["lab_broken"]


@pytest.mark.parametrize("mode,says", [("raise", "its sampler failed: RuntimeError: my stage is broken (" + __file__),
                                       ("outside", "its sampler proposed x00 = 1.7, outside [0, 1]"),
                                       ("negative", "its sampler proposed x00 = -0.25, outside [0, 1]"),
                                       ("relative", "its sampler proposed x01 = 1.25, outside [0, 1]"),
                                       ("nan", "its sampler proposed a value optuna refuses: `nan` is invalid value")])
def test_a_stage_whose_sampler_misbehaves_stops_naming_it_and_costs_no_budget(tmp_path, misbehaving_kind, mode, says):
    """A point outside the unit cube was evaluated, scored and took a budget slot (then five 'duplicate' draws and a
    silent switch to random search); a sampler that raised was a traceback naming neither stage nor kind. Now the
    stage is named, its trial ends FAIL uncounted, and the same study with the stage fixed goes on to its budget."""
    from optuna.trial import TrialState

    from hexdesign.errors import RunFailedError
    from hexdesign.optimize.config import OptimizerConfig, StageConfig
    from hexdesign.optimize.objective import AnalyticObjective
    from hexdesign.optimize.study import StudyRunner

    misbehaving_kind[0] = mode
    cfg = OptimizerConfig(stages=[StageConfig(name="s", kind="sobol", budget=2), StageConfig(name="lab", kind="lab_broken", budget=3)],
                          storage=f"sqlite:///{tmp_path}/o.db", study_name="lab", feasible_only=False)
    with pytest.raises(RunFailedError) as e:
        StudyRunner(AnalyticObjective(dim=3), cfg, 3, heartbeat_s=1).run()
    assert str(e.value).startswith(f"optimizer.stages[1] 'lab' (kind lab_broken): {says}"), str(e.value)
    runner = StudyRunner(AnalyticObjective(dim=3), cfg, 3, heartbeat_s=1)
    trials = runner.study.get_trials(deepcopy=False)
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 2 + [TrialState.FAIL]  # nothing of the bad point was evaluated
    assert trials[-1].user_attrs["stage_failed"] in str(e.value)
    misbehaving_kind[0] = "fixed"  # the lab fixes its sampler and runs the same command
    runner.run()
    done = [t for t in runner.study.get_trials(deepcopy=False) if t.user_attrs.get("stage") == "lab" and t.state == TrialState.COMPLETE]
    assert len(done) == 3 and all(0 <= v <= 1 for t in done for v in t.params.values())


def test_a_design_yaml_without_its_schema_line_is_one_line_naming_the_schemas(tmp_path):
    """Without `defaults: [/schema/design/...@_here_, _self_]` the option composes as a plain mapping (the apps take
    any design schema): inspect, evaluate and optimize failed on it with an AttributeError and left .hydra/ behind."""
    (tmp_path / "lab" / "design").mkdir(parents=True)
    (tmp_path / "lab" / "design" / "noschema.yaml").write_text("name: noschema\narm_length_m: 0.2\n")
    r = _app(["--config-dir", str(tmp_path / "lab"), "design=noschema", "hydra.run.dir=run"], tmp_path, tmp_path)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and lines == ["error: design: the design option 'noschema' names no schema: its YAML needs `defaults: "
                                           "[/schema/design/<schema>@_here_, _self_]` first, <schema> one of baseline, encoding"], r.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("body,says", [
    ("defaults:\n  - /schema/task/task@_here_\n  - _self_\nname: mine\n", "extends TaskConfig, not a design schema"),
    ("name: mine\narm_length_m: 0.2\n", "names no schema"),
])
def test_a_design_yaml_of_another_schema_is_refused_by_runs_and_by_name_lookups(tmp_path, body, says):
    """A design extending the task schema was an AttributeError in inspect; a lab baseline without its schema line in
    a comparison (looked up by name, load_option) was one too, after Hydra had written .hydra/."""
    from hexdesign.checked_config import app_config
    from hexdesign.errors import ConfigError

    (tmp_path / "design").mkdir()
    (tmp_path / "design" / "mine.yaml").write_text(body)
    with pytest.raises(ConfigError) as e:
        app_config("inspect", [f"hydra.searchpath=[file://{tmp_path}]", "design=mine"])
    assert str(e.value).startswith(f"design: the design option 'mine' {says}: its YAML needs `defaults: [/schema/design/<schema>@_here_")
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.compare", "--config-dir", str(tmp_path), "compare=smoke",
                        "compare.baselines=[mine]", "hydra.run.dir=run"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and len(lines) == 1 and says in lines[0], r.stderr[-2000:]
    assert not (tmp_path / "run").exists()
