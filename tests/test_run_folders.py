"""A run folder holds one run: given to the same app for another run (another design, other settings, another study),
it is refused in one line, exit code 2, before anything is written: every file byte for byte as it was (the evaluation
used to warn "ignoring ...: it is the checkpoint of another evaluation" and replace the earlier results, the study its
summary.json, history.csv and .hydra/). The same command again resumes as before, also after a kill at any point, and
so do settings that change no result (sim.cpu_threads, tracking). hexdesign/apps/run_folder.py."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.test_app_evaluate import TINY
from tests.test_compare_resume import TINY as TINY_COMPARE

ROOT = Path(__file__).resolve().parents[1]
# a longer training than TINY's (the kill tests stop it inside it): 3 stages of 30 epochs
LONGER = ["evaluation.seeds=2", "evaluation.epochs=[30,30,30]", "evaluation.keep=[2,1,1]"]


def _env() -> dict:
    return {**os.environ, "OMP_NUM_THREADS": "1",
            "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "plugins"), os.environ.get("PYTHONPATH", "")])}


def _cmd(app: str, folder: Path, *args: str, sweep: bool = False) -> list[str]:
    where = ["-m", f"hydra.sweep.dir={folder}"] if sweep else [f"hydra.run.dir={folder}"]
    return [sys.executable, "-m", f"hexdesign.apps.{app}", *where, *args]


def _run(app: str, folder: Path, *args: str, sweep: bool = False, timeout=300) -> subprocess.CompletedProcess:
    r = subprocess.run(_cmd(app, folder, *args, sweep=sweep), capture_output=True, text=True, env=_env(), timeout=timeout)
    assert r.returncode == 0, r.stderr[-3000:]
    return r


def _refused(app: str, folder: Path, *args: str, sweep: bool = False, timeout=120) -> str:
    """The one line of a refusal (exit code 2)."""
    r = subprocess.run(_cmd(app, folder, *args, sweep=sweep), capture_output=True, text=True, env=_env(), timeout=timeout)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, (r.returncode, r.stderr[-3000:])
    return r.stderr.strip()


def _hashes(folder: Path) -> dict:
    """Every file under `folder` (its hidden .hydra/ too) by its sha256, and every folder."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "folder"
            for p in sorted(folder.rglob("*"))}


def _log(folder: Path, app: str) -> str:
    return (folder / f"{app}.log").read_text()


@pytest.mark.timeout(1110)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_another_evaluation_in_an_evaluations_folder_is_refused_and_the_same_command_resumes(tmp_path):
    run = tmp_path / "run"
    _run("evaluate", run, "design=planar", *TINY)
    before = _hashes(run)
    assert {"summary.json", "policy.pt", "checkpoint.pt", "training_curves.csv", ".hydra/config.yaml"} <= set(before)
    head = f"error: hydra.run.dir: {run} holds the hexdesign-evaluate run of design planar on task smoke; this command is another"
    tail = "and would replace its files: choose another hydra.run.dir or remove it"
    assert _refused("evaluate", run, "design=franchi", *TINY) == (
        f"{head} (design franchi on task smoke; design.name: planar there, franchi here; design.motors) {tail}")
    assert _hashes(run) == before
    # the same design, other settings: another run too (its results would differ)
    assert _refused("evaluate", run, "design=planar", *TINY, "ppo.lr=0.001", "baseline_episodes=4") == (
        f"{head} (design planar on task smoke; ppo.lr: 0.0003 there, 0.001 here; baseline_episodes: 8 there, 4 here) {tail}")
    assert _refused("evaluate", run, "design=planar", *TINY, "task=task_b").startswith(f"{head} (design planar on task task_b; task.name")
    assert _hashes(run) == before
    # the same run refused inside the app (its MLflow store damaged): Hydra's record and log put back as they were
    (tmp_path / "bad.db").write_text("not a database")
    tracked = [o for o in TINY if o != "tracking=none"]
    assert _refused("evaluate", run, "design=planar", *tracked, f"tracking.tracking_uri=sqlite:///{tmp_path}/bad.db").startswith(
        "error: tracking.tracking_uri: ")
    assert _hashes(run) == before
    # the same command resumes (here: finishes again from the final checkpoint), on other threads and tracked or not
    _run("evaluate", run, "design=planar", *TINY, "sim.cpu_threads=1")
    assert "only the final measurement left" in _log(run, "evaluate") and "another evaluation" not in _log(run, "evaluate")


def _killed(cmd: list[str], ready, timeout=300) -> None:
    """Start `cmd`, SIGKILL it once ready() is true (the app still running)."""
    p = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + timeout
    while not ready() and p.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    assert p.poll() is None, "the app ended before it could be killed"
    p.send_signal(signal.SIGKILL)
    p.wait()


@pytest.mark.timeout(1200)
@pytest.mark.parametrize("when", ["before its first checkpoint", "after a halving boundary"])
def test_the_folder_of_a_killed_evaluation_is_refused_to_another_design_and_the_same_command_resumes(tmp_path, when):
    """Killed as soon as Hydra recorded the run (nothing resumable yet), or after its first checkpoint: another design is
    refused and the folder left as it was; the same command goes on (from the checkpoint, when there is one)."""
    run = tmp_path / "run"
    marker = run / (".hydra/overrides.yaml" if when.startswith("before") else "checkpoint.pt")  # Hydra's last record file
    _killed(_cmd("evaluate", run, "design=planar", *TINY, *LONGER), marker.exists)
    before = _hashes(run)
    line = _refused("evaluate", run, "design=franchi", *TINY, *LONGER)
    assert line.startswith(f"error: hydra.run.dir: {run} holds the hexdesign-evaluate run of design planar on task smoke; "), line
    assert _hashes(run) == before
    _run("evaluate", run, "design=planar", *TINY, *LONGER)
    assert ("resuming the evaluation from" in _log(run, "evaluate")) == (when == "after a halving boundary")


ANALYTIC = ["experiment=analytic", "optimizer.stages=[{name: r, kind: random, budget: 6}]"]


@pytest.mark.timeout(870)
def test_another_study_in_a_studys_folder_is_refused_and_the_same_study_resumes(tmp_path):
    run, storage = tmp_path / "run", f"sqlite:///{tmp_path}/a.db"
    _run("optimize", run, *ANALYTIC, f"optimizer.storage={storage}")
    before = _hashes(run)
    assert {"summary.json", "history.csv", ".hydra/config.yaml"} <= set(before)
    assert _refused("optimize", run, *ANALYTIC, f"optimizer.storage={storage}", "optimizer=tpe", "optimizer.study_name=analytic_tpe") == (
        f"error: hydra.run.dir: {run} holds the hexdesign-optimize run of study analytic in {storage}; this command is another "
        f"(study analytic_tpe in {storage}; optimizer.study_name: analytic there, analytic_tpe here) and would replace its files: "
        "choose another hydra.run.dir or remove it")
    assert "optimizer.storage" in _refused("optimize", run, *ANALYTIC, f"optimizer.storage=sqlite:///{tmp_path}/b.db")
    assert _hashes(run) == before and not (tmp_path / "b.db").exists()
    # the same study, with settings that are its own business (a larger budget, a time budget, a heartbeat): resumed
    r = _run("optimize", run, "experiment=analytic", "optimizer.stages=[{name: r, kind: random, budget: 8}]",
             f"optimizer.storage={storage}", "heartbeat_s=5", "stop_after_s=600")
    assert "resumed study 'analytic'" in r.stderr + r.stdout + _log(run, "optimize")


@pytest.mark.slow  # the same refusal as the evaluation's, through another app; slow for CI's 15 minutes
@pytest.mark.timeout(800)
def test_a_sweep_whose_job_folders_hold_other_runs_is_refused_and_the_same_jobs_resume(tmp_path):
    sweep = tmp_path / "sweep"
    _run("evaluate", sweep, "design=planar,franchi", *TINY, sweep=True)
    before = _hashes(sweep)
    assert _refused("evaluate", sweep, "design=franchi,planar", *TINY, sweep=True) == (
        f"error: hydra.sweep.dir: {sweep}/0 holds the hexdesign-evaluate run of design planar on task smoke; job 0 of this sweep "
        "(design=franchi) is another (design franchi on task smoke; design.name: planar there, franchi here; design.motors) and "
        "would replace its files: choose another hydra.sweep.dir or remove it")
    assert _hashes(sweep) == before
    _run("evaluate", sweep, "design=planar", *TINY, sweep=True)  # job 0 again: its own run, resumed
    assert "only the final measurement left" in _log(sweep / "0", "evaluate")


@pytest.mark.timeout(500)
def test_a_study_sweeps_folder_is_refused_to_another_study(tmp_path):
    """hexdesign's sweeper runs the study in the sweep folder (its launcher jobs in numbered subfolders)."""
    sweep, storage = tmp_path / "sweep", f"sqlite:///{tmp_path}/s.db"
    args = ["experiment=analytic", "hydra/sweeper=hexdesign", "optimizer.stages=[{name: r, kind: random, budget: 2}]", f"optimizer.storage={storage}"]
    _run("optimize", sweep, *args, sweep=True)
    before = _hashes(sweep)
    line = _refused("optimize", sweep, *args, "optimizer.study_name=other", sweep=True)
    assert line == (f"error: hydra.sweep.dir: {sweep} holds the hexdesign-optimize run of study analytic in {storage}; this sweep is "
                    f"another (study other in {storage}; optimizer.study_name: analytic there, other here) and would replace its "
                    "files: choose another hydra.sweep.dir or remove it")
    assert _hashes(sweep) == before


@pytest.mark.slow  # the same refusal as the evaluation's, through another app; slow for CI's 15 minutes
@pytest.mark.timeout(800)
def test_another_comparison_in_a_comparisons_folder_is_refused_and_the_same_command_resumes(tmp_path):
    run = tmp_path / "run"
    _run("compare", run, *TINY_COMPARE)
    before = _hashes(run)
    assert {"summary.json", "results.csv", "checkpoints/default-smoke.pt"} <= set(before)
    line = _refused("compare", run, *TINY_COMPARE, "compare.baselines=[planar]")
    assert line == (f"error: hydra.run.dir: {run} holds the hexdesign-compare run of comparison smoke of fixed_xi, planar, franchi "
                    "on smoke; this command is another (comparison smoke of fixed_xi, planar on smoke; compare.baselines: "
                    '["planar", "franchi"] there, ["planar"] here) and would replace its files: choose another hydra.run.dir or remove it')
    assert _hashes(run) == before
    _run("compare", run, *TINY_COMPARE, "compare.sim.cpu_threads=1")
    assert "only the final measurement left" in _log(run, "compare")
