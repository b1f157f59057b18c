"""A design study on a real Slurm cluster: sweeps/slurm_local.sh starts one on this machine (Debian's
slurm-wlm, slurmdbd, munge, mariadb-server), the study's evaluations run as Slurm jobs through the
sweeper and hydra-submitit-launcher, one of them is cancelled with scancel mid-evaluation, and the
storage must end exactly as a run through Hydra's basic (in-process) launcher leaves it."""

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "sweeps" / "slurm_local.sh"
DAEMONS = ("munged", "mariadbd", "mariadb-install-db", "slurmdbd", "slurmctld", "slurmd", "sbatch", "sacct", "scancel")
STAGES = "optimizer.stages=[{name: sobol, kind: sobol, budget: 4},{name: cmaes, kind: cmaes, budget: 4, popsize: 4}]"
DETERMINISTIC_STAGES = ("sobol", "cmaes")


def _free_ports(n):
    socks = [socket.socket() for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


@pytest.fixture(scope="module")
def slurm_env(tmp_path_factory):
    """A fresh single-node cluster (own state directory and ports) for this module; the environment
    its clients (sbatch, sacct, submitit) need."""
    missing = [d for d in DAEMONS if not shutil.which(d)]
    if missing:
        pytest.skip(f"Slurm test needs Debian's slurm-wlm slurmdbd munge mariadb-server (missing: {' '.join(missing)})")
    state = tmp_path_factory.mktemp("slurm")
    ctld, slurmd, dbd, db = _free_ports(4)
    env = {**os.environ, "HEXDESIGN_SLURM_DIR": str(state), "HEXDESIGN_SLURM_NO_INSTALL": "1", "HEXDESIGN_SLURM_CTLD_PORT": str(ctld),
           "HEXDESIGN_SLURM_SLURMD_PORT": str(slurmd), "HEXDESIGN_SLURM_DBD_PORT": str(dbd), "HEXDESIGN_SLURM_DB_PORT": str(db)}
    r = subprocess.run(["bash", str(SCRIPT), "start"], env=env, capture_output=True, text=True, timeout=300)
    try:
        assert r.returncode == 0, r.stdout + r.stderr
        again = subprocess.run(["bash", str(SCRIPT), "start"], env=env, capture_output=True, text=True, timeout=120)
        assert again.returncode == 0 and "up: node" in again.stderr, again.stderr  # idempotent: the running cluster is kept
        yield {**env, "SLURM_CONF": str(state / "etc" / "slurm.conf")}
    finally:
        stop = subprocess.run(["bash", str(SCRIPT), "stop"], env=env, capture_output=True, text=True, timeout=180)
        assert stop.returncode == 0, stop.stderr
        status = subprocess.run(["bash", str(SCRIPT), "status"], env=env, capture_output=True, text=True, timeout=60)
        assert status.returncode == 3 and "running" not in status.stdout, status.stdout  # every daemon is gone


def _study(tmp_path, tag, *extra):
    return [sys.executable, "-m", "hexdesign.apps.optimize", "-m", "hydra/sweeper=hexdesign", "experiment=analytic",
            f"optimizer.storage=sqlite:///{tmp_path}/{tag}.db", f"hydra.sweep.dir={tmp_path}/{tag}", "optimizer.batch_size=4", STAGES, *extra]


def _trials(tmp_path, tag):
    return optuna.load_study(study_name="analytic", storage=f"sqlite:///{tmp_path}/{tag}.db").get_trials()


def _designs(trials, stage):
    return sorted(tuple(sorted(t.params.items())) for t in trials if t.state == optuna.trial.TrialState.COMPLETE and t.user_attrs["stage"] == stage)


def _sacct(env, name):
    """JobID -> State of the jobs called name, once accounting has recorded how each ended (the sweeper
    reads a job's result file as soon as it is written, before slurmctld reports the job's end)."""
    deadline = time.time() + 90
    while True:
        out = subprocess.run(["sacct", "-X", "-n", "-P", "--name", name, "-S", "2000-01-01", "-o", "JobID,State"],
                             env=env, capture_output=True, text=True, timeout=60, check=True).stdout
        jobs = dict(line.split("|", 1) for line in out.splitlines() if line)
        if not any(state in ("PENDING", "RUNNING", "COMPLETING", "REQUEUED") for state in jobs.values()) or time.time() > deadline:
            return jobs
        time.sleep(1)


def _job_of(job_dir, deadline):
    """The Slurm id of the launcher job whose Hydra directory is job_dir, once its evaluation has started."""
    while time.time() < deadline:
        try:
            return str(yaml.safe_load((job_dir / ".hydra" / "hydra.yaml").read_text())["hydra"]["job"]["id"])
        except (OSError, TypeError, KeyError, yaml.YAMLError):
            time.sleep(0.2)
    raise AssertionError(f"no launcher job started in {job_dir}")


def _xi(job_dir):
    return next(o for o in yaml.safe_load((job_dir / ".hydra" / "overrides.yaml").read_text()) if o.startswith("design.xi="))


@pytest.mark.timeout(900)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_a_study_on_a_slurm_cluster_retries_a_cancelled_job_and_ends_as_a_local_run(slurm_env, tmp_path):
    reference = subprocess.run(_study(tmp_path, "local", "hydra/launcher=basic"), capture_output=True, text=True, timeout=300)
    assert reference.returncode == 0, reference.stderr[-3000:]

    name = f"hexdesign-test-{os.getpid()}"
    cmd = _study(tmp_path, "slurm", "hydra/launcher=submitit_slurm", "objective.delay_s=8", f"hydra.launcher.name={name}",
                 "hydra.launcher.cpus_per_task=1", "hydra.launcher.timeout_min=10")
    log = open(tmp_path / "slurm.log", "w")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=slurm_env, text=True)
    try:
        cancelled = _job_of(tmp_path / "slurm" / "0", time.time() + 240)  # the first job of the first batch
        time.sleep(1.5)  # inside its evaluation (objective.delay_s), more than KillWait before its end
        subprocess.run(["scancel", cancelled], env=slurm_env, check=True, timeout=60)
        proc.wait(timeout=480)
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    out = (tmp_path / "slurm.log").read_text()
    assert proc.returncode == 0, out[-4000:]

    jobs = _sacct(slurm_env, name)
    assert jobs[cancelled].startswith("CANCELLED"), jobs
    # the sweeper's side: the cancelled job is an interrupted outcome (to retry), not a failed evaluation
    assert f"launcher job {cancelled} ended CANCELLED" in out and "interrupted, to be retried" in out, out[-4000:]
    assert sum(state == "COMPLETED" for state in jobs.values()) >= 8, jobs  # the evaluations ran as Slurm jobs
    # the cancelled design was evaluated again by a later job
    job_dirs = sorted((p for p in (tmp_path / "slurm").iterdir() if p.name.isdigit()), key=lambda p: int(p.name))
    assert _xi(job_dirs[0]) in [_xi(d) for d in job_dirs[1:]]

    local, slurm = _trials(tmp_path, "local"), _trials(tmp_path, "slurm")
    count = lambda trials: {s: sum(t.state == optuna.trial.TrialState.COMPLETE and t.user_attrs.get("stage") == s for t in trials)
                            for s in ("sobol", "cmaes")}
    assert count(slurm) == count(local) == {"sobol": 4, "cmaes": 4}
    for stage in DETERMINISTIC_STAGES:
        assert _designs(slurm, stage) == _designs(local, stage), stage
    left = [t.number for t in slurm if t.state in (optuna.trial.TrialState.RUNNING, optuna.trial.TrialState.WAITING)]
    assert not left
    # whatever else the study recorded for the cancelled evaluation is that same design, evaluated since
    complete = {tuple(sorted(t.params.items())) for t in slurm if t.state == optuna.trial.TrialState.COMPLETE}
    assert all(tuple(sorted(t.params.items())) in complete for t in slurm if t.state != optuna.trial.TrialState.COMPLETE)
