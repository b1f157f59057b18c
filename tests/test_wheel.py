"""The built wheel runs the apps on its own: .ci/wheel_check (what CI runs after the suite) builds it,
installs it into a fresh venv outside the checkout and runs hexdesign-inspect and the study sweeper
from there, refusing if the code or the plugins imported are not the venv's."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # about a minute on 2 cores (a build, a venv, two app runs); CI runs the script itself
def test_the_wheel_runs_the_apps_from_a_fresh_venv_outside_the_checkout(tmp_path):
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    r = subprocess.run(["bash", str(ROOT / ".ci" / "wheel_check")], capture_output=True, text=True, env=env, timeout=540)
    assert r.returncode == 0, r.stdout + r.stderr[-3000:]
    said = r.stdout
    assert "import from the venv" in said and "hexdesign-inspect design=planar wrote" in said, said
    assert "hydra/sweeper=hexdesign experiment=analytic wrote" in said, said
    assert not list(tmp_path.glob("hexdesign-wheel.*")), "the script leaves nothing behind"
