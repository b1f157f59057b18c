"""Writes the machine refuses in the middle of a run (a full disk, `ulimit -f`, a folder made read-only or removed):
one line naming the file or store and exit code 1, nothing half-written kept, nothing finished lost, and the same
command goes on. The file writers are hexdesign.files.atomic_write's; a study gives the batch back uncounted
(objective.guarded); the console lines are apps.common.write_refused's."""

from __future__ import annotations

import errno
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import optuna
import pytest
import torch

from hexdesign.errors import WriteFailedError
from hexdesign.files import atomic_write, write_json

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'plugins'}", "OMP_NUM_THREADS": "1"}


def disk_full(path="x") -> WriteFailedError:
    return WriteFailedError(path, OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))


def app(name: str, *overrides: str, fsize: int | None = None, timeout: int = 300):
    """The app at the console; `fsize`: RLIMIT_FSIZE in bytes (a write past it fails with EFBIG, as Python ignores
    SIGXFSZ)."""
    limit = (lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, resource.RLIM_INFINITY))) if fsize else None
    return subprocess.run([sys.executable, "-m", f"hexdesign.apps.{name}", *overrides], capture_output=True, text=True,
                          timeout=timeout, env=ENV, preexec_fn=limit)


def one_error_line(r) -> str:
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr[-3000:]
    line = [x for x in r.stderr.splitlines() if x.strip()][-1]
    assert line.startswith("error: "), r.stderr[-3000:]
    return line


# ---------------------------------------------------------------------------------------------- the writers
def test_a_refused_write_keeps_the_old_file_names_the_target_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "summary.json"
    write_json(target, {"old": 1})
    with pytest.raises(WriteFailedError) as e, atomic_write(target) as tmp:
        tmp.write_text('{"new": ')  # half of it, then the disk is full
        raise RuntimeError("unexpected pos 1 vs 2") from OSError(errno.ENOSPC, "No space left on device")  # torch's way
    assert e.value.path == str(target) and str(e.value) == f"could not write {target}: No space left on device"
    assert target.read_text() == '{\n  "old": 1\n}' and [p.name for p in tmp_path.iterdir()] == ["summary.json"]
    with pytest.raises(KeyboardInterrupt), atomic_write(target) as tmp:  # Ctrl-C stays Ctrl-C, and leaves nothing either
        tmp.write_text("x")
        raise KeyboardInterrupt
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_a_checkpoint_torch_could_not_write_is_named_and_the_previous_one_stays(tmp_path, monkeypatch):
    from hexdesign.evaluation import checkpoint

    path = tmp_path / "checkpoint.pt"
    checkpoint.save(path, {"fingerprint": "a", "x": torch.ones(3)})

    def efbig(obj, f):  # torch.save past RLIMIT_FSIZE: its writer's OSError, then its own RuntimeError over it
        f.write(b"half")
        try:
            raise OSError(errno.EFBIG, "File too large")
        except OSError:
            raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 159680 vs 159620") from None

    monkeypatch.setattr(torch, "save", efbig)
    with pytest.raises(WriteFailedError, match=f"could not write {path}: File too large"):
        checkpoint.save(path, {"fingerprint": "a", "x": torch.zeros(3)})
    monkeypatch.undo()
    assert torch.equal(checkpoint.load(path, "a")["x"], torch.ones(3)) and [p.name for p in tmp_path.iterdir()] == ["checkpoint.pt"]


def test_an_export_cut_short_by_a_write_leaves_no_export(tmp_path, monkeypatch):
    """policy.c half written (a full disk) beside policy.onnx and policy.h: nothing of the export stays to be deployed."""
    from hexdesign.checked_config import app_config
    from hexdesign.evaluation.halving import policy_state
    from hexdesign.rl.networks import ActorCritic
    from hexdesign.sim2real import deploy, export

    torch.save(policy_state(ActorCritic(1, 15, 6, [8], seed=3), 0), tmp_path / "policy.pt")

    def cut(policy, directory, prefix="policy"):
        h, c = export.export_c(policy, directory, prefix)
        c.write_text(c.read_text()[:100])
        raise disk_full(c)

    monkeypatch.setattr(deploy, "export_c", cut)
    out = tmp_path / "out"
    with pytest.raises(WriteFailedError):
        deploy.export_policy(app_config("export", [f"run={tmp_path / 'policy.pt'}"]), out)
    assert sorted(p.name for p in out.iterdir()) == []


# ---------------------------------------------------------------------------------------------- studies
def test_a_study_stopped_by_a_full_disk_counts_no_failure_and_the_same_command_retries_the_design(tmp_path):
    """Before: the design whose evaluation could not write its files ended FAIL and counted, and so did every design
    after it while the disk stayed full (a whole budget of failures that say nothing of the designs)."""
    from dataclasses import dataclass

    from hexdesign.optimize.config import OptimizerConfig, StageConfig
    from hexdesign.optimize.objective import AnalyticObjective
    from hexdesign.optimize.study import StudyRunner

    @dataclass
    class FullAtThird(AnalyticObjective):
        calls: int = 0

        def _one(self, xi):
            self.calls += 1
            if self.calls == 3:
                raise disk_full(tmp_path / "evaluations" / "trial-0002" / "policy.pt")
            return super()._one(xi)

    cfg = OptimizerConfig(stages=[StageConfig(name="r", kind="random", budget=5)], storage=f"sqlite:///{tmp_path}/s.db", study_name="s")
    first = StudyRunner(FullAtThird(dim=3), cfg, 3, heartbeat_s=1)
    with pytest.raises(WriteFailedError):
        first.run()
    trials = optuna.load_study(study_name="s", storage=cfg.storage).trials
    given_back = [t for t in trials if t.state.name == "FAIL"]
    assert len(first.counted("r")) == 2 and len(given_back) == 1 and given_back[0].user_attrs.get("interrupted")
    assert not [t for t in trials if t.state.name == "RUNNING"]  # closed by this worker, not left to a resume

    again = StudyRunner(AnalyticObjective(dim=3), cfg, 3, heartbeat_s=1)
    again.run()
    done = again.counted("r")
    assert len(done) == 5 and all(t.value is not None for t in done)
    retried = [t for t in done if np.allclose(again.xi_of(t), first.xi_of(given_back[0]))]
    assert len(retried) == 1 and retried[0].number > given_back[0].number  # the same design, evaluated once, after


@pytest.mark.parametrize("error", [ConnectionResetError("the simulator service went away"),
                                   FileNotFoundError(errno.ENOENT, "No such file or directory", "mesh.stl"),
                                   PermissionError(errno.EACCES, "Permission denied", "/data/in.csv")])
def test_an_oserror_that_is_no_refused_write_stays_the_designs_failure(tmp_path, error):
    """Only a write the machine refused stops a study: a plugin objective's lost connection or unreadable input is
    its design's failure (FAIL, counted, with its error), as any other exception, and the study goes on."""
    from dataclasses import dataclass

    from hexdesign.optimize.config import OptimizerConfig, StageConfig
    from hexdesign.optimize.objective import AnalyticObjective
    from hexdesign.optimize.study import StudyRunner

    @dataclass
    class FailsSecond(AnalyticObjective):
        calls: int = 0

        def _one(self, xi):
            self.calls += 1
            if self.calls == 2:
                raise error
            return super()._one(xi)

    cfg = OptimizerConfig(stages=[StageConfig(name="r", kind="random", budget=4)], storage=f"sqlite:///{tmp_path}/s.db", study_name="s")
    runner = StudyRunner(FailsSecond(dim=3), cfg, 3, heartbeat_s=1)
    runner.run()
    trials = optuna.load_study(study_name="s", storage=cfg.storage).trials
    failed = [t for t in trials if t.state.name == "FAIL"]
    assert len(failed) == 1 and type(error).__name__ in failed[0].user_attrs.get("error", "") and len(runner.counted("r")) == 4


def test_the_airframe_objective_does_not_retrain_designs_one_by_one_after_a_refused_checkpoint(tmp_path, design_of, constants):
    """The batch's failure fell back to training each design alone, without its checkpoint, then a FAIL each."""
    from hexdesign.optimize.airframe_objective import AirframeObjective

    class Refusing:
        calls = 0

        def evaluate_many(self, airframes, stop=None, **kw):
            self.calls += 1
            raise disk_full(tmp_path / "batch.pt")

    evaluator = Refusing()
    obj = AirframeObjective(design_of("hex15"), constants, evaluator, tmp_path, render=False, checkpoint_dir=tmp_path)
    with pytest.raises(WriteFailedError):
        obj.evaluate([[0.5] * 15])
    assert evaluator.calls == 1


def test_a_launcher_job_whose_machine_refuses_a_write_is_retried_not_failed(tmp_path, monkeypatch):
    from hexdesign.checked_config import app_config
    from hexdesign.optimize import run

    class Refusing:
        def evaluate(self, xs):
            raise disk_full(tmp_path / "checkpoints" / "batch.pt")

    monkeypatch.setattr(run, "make_objective", lambda cfg, out: Refusing())
    cfg = app_config("optimize", ["experiment=analytic", "role=evaluate", f"design.xi=[{','.join(['0.5'] * 15)}]"])
    o = run.evaluate_design(cfg, tmp_path)
    assert o.interrupted and o.value is None and "No space left on device" in o.error


# ---------------------------------------------------------------------------------------------- the console
@pytest.mark.timeout(660)  # two apps of 300 s each + a margin (tests/test_suite_timeouts.py)
def test_the_storage_past_the_file_size_limit_is_one_line_and_the_same_command_resumes(tmp_path):
    """`ulimit -f` below what the study's SQLite file grows to: optuna said only "An exception is raised during the
    commit ... e.g. exceeding max length", under a traceback; the rerun goes on to the full budget."""
    storage = f"sqlite:///{tmp_path}/a.db"
    args = ["experiment=analytic", "optimizer.stages=[{name: r, kind: random, budget: 20}]", f"optimizer.storage={storage}",
            f"hydra.run.dir={tmp_path}/run"]
    line = one_error_line(app("optimize", *args, fsize=165_000))
    assert line.startswith(f"error: optimizer.storage: writing {storage} failed: ") and "the same command resumes" in line
    r = app("optimize", *args)
    assert r.returncode == 0 and "resumed study 'analytic'" in r.stderr + r.stdout, r.stderr[-3000:]
    trials = optuna.load_study(study_name="analytic", storage=storage).trials
    evaluated = [t for t in trials if t.state.name == "COMPLETE" and not t.user_attrs.get("rejected")]  # a rejected draw is a trial too
    assert len(evaluated) == 20 and all(t.state.name != "RUNNING" for t in trials)
    assert len({tuple(sorted(t.params.items())) for t in evaluated}) == 20  # none evaluated twice


@pytest.mark.timeout(660)  # two apps of 300 s each + a margin (tests/test_suite_timeouts.py)
def test_a_figure_past_the_file_size_limit_is_one_line_and_no_summary_claims_the_result(tmp_path):
    """render.png refused: before, a traceback, and summary.json (written first) was kept as if the run were whole."""
    out = tmp_path / "run"
    line = one_error_line(app("inspect", "design=planar", f"hydra.run.dir={out}", fsize=50_000))
    assert line.startswith(f"error: could not write {out}/render.png: File too large; nothing half-written was kept")
    assert sorted(p.name for p in out.iterdir() if p.name != ".hydra") == ["inspect.log"]
    r = app("inspect", "design=planar", f"hydra.run.dir={out}")
    assert r.returncode == 0 and {"summary.json", "render.png", "envelope.png"} <= {p.name for p in out.iterdir()}, r.stderr[-2000:]
