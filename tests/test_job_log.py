"""Hydra's job log holds a study's story (hexdesign/conf/hydra/job_logging/hexdesign.yaml): each evaluation's
start and result, a failed evaluation's reason, the resume of a study, the result line; the console shows
hexdesign's own records as plain lines and ends with the list of files written."""

from __future__ import annotations

import logging
import re
import subprocess
import sys

from hexdesign.logs import ConsoleFormatter


def _optimize(tmp_path, run: str, budget: int) -> subprocess.CompletedProcess:
    # designs with xi[0] above 0.5 give NaN: a failed evaluation with its reason
    cmd = [sys.executable, "-m", "hexdesign.apps.optimize", "experiment=analytic", f"optimizer.storage=sqlite:///{tmp_path}/s.db",
           f"hydra.run.dir={tmp_path}/{run}", "objective.nan_above=0.5",
           f"optimizer.stages=[{{name: sobol, kind: sobol, budget: {budget}, seed: 0}}]"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_a_studys_job_log_tells_each_evaluation_its_failures_and_its_resume(tmp_path):
    r = _optimize(tmp_path, "run1", budget=4)
    assert r.returncode == 0, r.stderr[-3000:]
    text = (tmp_path / "run1" / "optimize.log").read_text()
    started = re.findall(r"\[hexdesign\.optimize\.study\]\[INFO\] - trial (\d+) \(sobol, slot (\d)\): evaluating xi=\[", text)
    ended = re.findall(r"\[INFO\] - trial (\d+) \(sobol, slot \d\): (FAIL: non-finite value nan|scored -?\d[\d.e+-]*)$", text, flags=re.M)
    assert sorted(started) == [(str(k), str(k)) for k in range(4)], text
    assert sorted(n for n, _ in ended) == ["0", "1", "2", "3"], text
    assert any(v.startswith("FAIL") for _, v in ended) and any(not v.startswith("FAIL") for _, v in ended), text
    assert "study 'analytic': every stage finished; best " in text
    assert re.search(r"\[INFO\] - (best|no feasible).*; evaluations \{'sobol': 4\}", text), text
    # the console: the same records as plain lines, then the files written (nothing after them)
    assert "trial 0 (sobol, slot 0): evaluating xi=[" in r.stdout and "[hexdesign" not in r.stdout
    assert r.stdout.rstrip().splitlines()[-1].strip().startswith("study analytic in sqlite:///")

    r = _optimize(tmp_path, "run2", budget=6)  # the same study with a larger budget: resumed, two more evaluations
    assert r.returncode == 0, r.stderr[-3000:]
    text = (tmp_path / "run2" / "optimize.log").read_text()
    assert "resumed study 'analytic': 4 evaluations on record, 0 interrupted evaluations to retry" in text
    assert re.findall(r"trial (\d+) \(sobol, slot (\d)\): evaluating", text) == [("4", "4"), ("5", "5")], text


def test_the_console_shows_hexdesigns_info_plainly_and_names_everything_else():
    f = ConsoleFormatter()
    record = lambda name, level: logging.LogRecord(name, level, __file__, 1, "said %s", ("this",), None)
    assert f.format(record("hexdesign.optimize.study", logging.INFO)) == "said this"
    assert f.format(record("__main__", logging.INFO)) == "said this"
    assert f.format(record("hexdesign.optimize.study", logging.WARNING)) == "[hexdesign.optimize.study][WARNING] - said this"
    assert f.format(record("alembic.runtime", logging.INFO)) == "[alembic.runtime][INFO] - said this"
    assert f.format(record("hexdesignish", logging.INFO)) == "[hexdesignish][INFO] - said this"


def test_a_tracked_studys_start_prints_no_mlflow_database_notices(tmp_path):
    """A newcomer's trial: `INFO mlflow.store.db.utils: Creating initial MLflow database tables...` and `Updating database
    tables` on the console at the start of a study tracked in a new MLflow store. The apps' logging config keeps that
    logger at WARNING (mlflow sets only its top logger when imported); the runs are tracked as before."""
    cmd = [sys.executable, "-m", "hexdesign.apps.optimize", "experiment=analytic", f"optimizer.storage=sqlite:///{tmp_path}/s.db",
           "tracking=mlflow", f"tracking.tracking_uri=sqlite:///{tmp_path}/mlflow.db", f"tracking.artifact_root={tmp_path}/art",
           f"hydra.run.dir={tmp_path}/run", "optimizer.stages=[{name: sobol, kind: sobol, budget: 2, seed: 0}]"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    said = r.stdout + r.stderr
    assert "database tables" not in said and "mlflow.store" not in said, said[-3000:]
    assert (tmp_path / "mlflow.db").exists() and f"MLflow runs in sqlite:///{tmp_path}/mlflow.db" in r.stdout, r.stdout[-3000:]
