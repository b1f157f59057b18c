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


def test_a_plugin_that_cannot_be_imported_is_one_warning_line_and_the_app_goes_on(tmp_path):
    root = _plugin(tmp_path / "lab", "lab_design", "import no_such_module_of_the_lab  # noqa\n")
    r = _app(["--help"], root, tmp_path)
    assert r.returncode == 0, r.stderr
    warned = [line for line in r.stderr.splitlines() if line.strip()]
    assert warned == ["warning: plugin hydra_plugins.lab_design was not loaded (ModuleNotFoundError : No module named "
                      "'no_such_module_of_the_lab'); the options it adds are missing"], r.stderr
    assert "hexdesign-inspect" in r.stdout
