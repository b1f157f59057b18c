"""Every app starts as its installed console script (as the README calls them), not only as a module."""

import shutil
import subprocess

import pytest

APPS = ["inspect", "evaluate", "optimize", "bench", "fit-motor", "export", "compare", "report", "play"]


@pytest.mark.parametrize("app", APPS)
def test_console_script_composes_its_config(app, tmp_path):
    exe = shutil.which(f"hexdesign-{app}")
    if exe is None:
        pytest.skip(f"hexdesign-{app} is not installed (pip install -e .)")
    r = subprocess.run([exe, "--cfg", "job"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip()


def test_inspect_runs_as_a_console_script(tmp_path):
    exe = shutil.which("hexdesign-inspect")
    if exe is None:
        pytest.skip("hexdesign-inspect is not installed (pip install -e .)")
    r = subprocess.run([exe, "design=rajappa", f"hydra.run.dir={tmp_path}/run"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "run" / "summary.json").exists()
