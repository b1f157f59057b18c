"""Issue #15's refusals at the console, where that is the point: one line `error: <field>: ...`, exit code 2,
and nothing written: no run folder (Hydra's outputs/<date>/<time> included), no change to a storage."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'plugins'}", "OMP_NUM_THREADS": "1"}


def run_app(app: str, cwd: Path, *overrides: str):
    """The app as a user starts it: in `cwd`, with Hydra's default run folder (outputs/<date>/<time>)."""
    return subprocess.run([sys.executable, "-m", f"hexdesign.apps.{app}", *overrides], capture_output=True, text=True,
                          timeout=300, cwd=cwd, env=ENV)


def refused_with_one_line(r, field: str, code: int = 2) -> str:
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == code, r.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith(f"error: {field}: "), r.stderr[-2000:]
    return lines[0]


@pytest.mark.parametrize("app,override,field", [
    ("inspect", "airframe.k_f=nan", "airframe.k_f"),
    ("evaluate", "+nosuchkey=1", "nosuchkey"),
    ("optimize", "design=franchi", "design"),  # a fixed design where the optimizer needs an encoding
])
def test_a_refused_setting_leaves_no_run_folder(tmp_path, app, override, field):
    refused_with_one_line(run_app(app, tmp_path, override), field)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("app,override", [("inspect", "design=null"), ("evaluate", "airframe="), ("optimize", "task=~")])
def test_a_group_given_no_option_is_one_line_not_hydras_traceback(tmp_path, app, override):
    line = refused_with_one_line(run_app(app, tmp_path, override), override.split("=")[0])
    assert "choose one of the" in line and list(tmp_path.iterdir()) == []


def test_a_layout_the_repair_cannot_fix_is_one_line_and_no_traceback(constants, design_of):
    """Propellers of 0.9 m on the paper's arms: no collision-free layout; a RunFailedError (the apps: one line, exit 1)."""
    from dataclasses import replace

    from hexdesign.design.build import design_layout
    from hexdesign.design.repair import repair
    from hexdesign.errors import RepairFailedError, RunFailedError

    big = replace(constants, propeller_diameter_m=0.9)
    with pytest.raises(RepairFailedError, match=r"propellers of 0.9 m.*airframe.propeller_diameter_m") as e:
        repair(design_layout(design_of("planar"), big), big, maxiter=5, popsize=4)
    assert isinstance(e.value, RunFailedError) and "\n" not in str(e.value)


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
@pytest.mark.parametrize("app", ["evaluate", "optimize"])
def test_cuda_without_a_gpu_is_one_line_before_any_work(tmp_path, app):
    line = refused_with_one_line(run_app(app, tmp_path, "sim.device=cuda"), "sim.device")
    assert "no usable CUDA GPU" in line and list(tmp_path.iterdir()) == []


def test_a_damaged_storage_found_inside_the_app_leaves_nothing_either(tmp_path):
    db = tmp_path / "study.db"
    db.write_bytes(b"SQLite format 3\x00" + os.urandom(50_000))
    before = db.read_bytes()
    line = refused_with_one_line(run_app("optimize", tmp_path, "experiment=analytic", f"optimizer.storage=sqlite:///{db}"),
                                 "optimizer.storage")
    assert "damaged SQLite database" in line and db.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.db"]  # the run folder Hydra made is gone again


def test_fit_motor_refuses_a_header_only_log_without_creating_outputs(tmp_path):
    (tmp_path / "log.csv").write_text("time_s,motor,command_rps,measured_rps\n")
    refused_with_one_line(run_app("fit_motor", tmp_path, "data=log.csv"), "data")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]


@pytest.fixture
def policy_file(tmp_path):
    from hexdesign.evaluation.halving import policy_state
    from hexdesign.rl.networks import ActorCritic

    state = policy_state(ActorCritic(1, 15, 6, [16, 16], seed=3), 3)
    torch.save(state, tmp_path / "policy.pt")
    state["actor.weights.1"][0, 0] = float("nan")
    torch.save(state, tmp_path / "nan.pt")
    return tmp_path


def test_export_refuses_non_finite_weights(policy_file):
    line = refused_with_one_line(run_app("export", policy_file, "run=nan.pt"), "run")
    assert "non-finite values in actor.weights.1" in line
    assert sorted(p.name for p in policy_file.iterdir()) == ["nan.pt", "policy.pt"]


def test_export_exits_non_zero_beyond_its_tolerance_and_keeps_no_export(policy_file):
    r = run_app("export", policy_file, "run=policy.pt", "tolerance=1e-12", "hydra.run.dir=out")
    line = refused_with_one_line(r, "tolerance", code=1)
    assert "differs from torch by" in line and "> 1e-12" in line
    assert not list((policy_file / "out").glob("policy.*"))
    r = run_app("export", policy_file, "run=policy.pt", "hydra.run.dir=ok")
    assert r.returncode == 0, r.stderr[-2000:]
    assert (policy_file / "ok" / "policy.onnx").exists() and "within the tolerance" in r.stdout
