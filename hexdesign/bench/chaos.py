"""The chaos benchmark: workers of one study killed with SIGKILL at random instants and at every
named phase of an evaluation, each restarted at once; then the storage is checked.

Each worker is `python -m hexdesign.apps.optimize experiment=analytic` (sobol -> gp -> cmaes on one
storage). Half the kills land at a random instant, half inside a named phase: the restarted worker is
armed with HEXDESIGN_PAUSE_AT (hexdesign.optimize.faults), parks there and is killed there. At the end:
lost (budget slots never evaluated), repeated (one design evaluated twice), orphaned (trials left
RUNNING or WAITING), overshoot (evaluations beyond a stage's budget): all must be 0.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hexdesign.optimize.faults import PHASES

STUDY = "chaos"


def chaos_stages(evaluations: int) -> list[dict]:
    """sobol 40 %, gp 20 %, cmaes 40 % (populations of 8, 4 below 60 evaluations) of the evaluations."""
    sobol, gp = round(0.4 * evaluations), round(0.2 * evaluations)
    return [{"name": "sobol", "kind": "sobol", "budget": sobol, "seed": 0},
            {"name": "gp", "kind": "gp", "budget": gp, "seed": 0},
            {"name": "cmaes", "kind": "cmaes", "budget": evaluations - sobol - gp, "popsize": 8 if evaluations >= 60 else 4,
             "sigma0": 0.2, "seed": 0}]


def _stages_override(stages: list[dict]) -> str:
    return "optimizer.stages=[" + ",".join("{" + ", ".join(f"{k}: {v}" for k, v in s.items()) + "}" for s in stages) + "]"


@dataclass
class _Worker:
    index: int
    proc: subprocess.Popen
    pause_file: Path
    armed: str | None
    number: int = 0


class Chaos:
    def __init__(self, storage: str, out: Path, workers: int, evaluations: int, kills: int, seed: int,
                 delay_s: float, heartbeat_s: int, tracking: bool = True, log=print):
        self.storage, self.out, self.n_workers, self.kills_wanted = storage, Path(out), workers, kills
        self.stages = chaos_stages(evaluations)
        self.rng = np.random.default_rng(seed)
        self.delay_s, self.heartbeat_s, self.tracking, self.log = delay_s, heartbeat_s, tracking, log
        self.kills: list[dict] = []
        self.unexpected_exits: list[int] = []
        self.spawned = 0
        self.phases_left = [p for p in PHASES]  # every phase is hit once before any twice
        self.out.mkdir(parents=True, exist_ok=True)

    # ------------------------------------------------------------------ workers
    def _cmd(self, n: int) -> list[str]:
        cmd = [sys.executable, "-m", "hexdesign.apps.optimize", "experiment=analytic", f"optimizer.storage={self.storage}",
               f"optimizer.study_name={STUDY}", f"objective.delay_s={self.delay_s}", f"heartbeat_s={self.heartbeat_s}",
               _stages_override(self.stages), f"hydra.run.dir={self.out}/runs/{n:03d}"]
        if self.tracking:
            cmd += ["tracking=mlflow", f"tracking.tracking_uri=sqlite:///{self.out}/mlflow.db", f"tracking.artifact_root={self.out}/mlartifacts"]
        return cmd

    def _arm(self) -> str | None:
        """The phase the next worker parks at: every second kill is a phase kill, the others random."""
        if len(self.kills) + self._armed_count() >= self.kills_wanted or (len(self.kills) + self._armed_count()) % 2:
            return None
        if not self.phases_left:
            self.phases_left = list(PHASES)
        phase = self.phases_left.pop(int(self.rng.integers(len(self.phases_left))))
        return f"{phase}:{int(self.rng.integers(1, 3))}"

    def _armed_count(self) -> int:
        return sum(w.armed is not None and w.proc.poll() is None and not w.pause_file.exists() for w in self.workers)

    def _spawn(self, index: int) -> _Worker:
        n = self.spawned
        self.spawned += 1
        pause = self.out / f"pause-{n:03d}"
        armed = self._arm()
        env = {**os.environ, "HEXDESIGN_PAUSE_FILE": str(pause)}
        env.pop("HEXDESIGN_PAUSE_AT", None)
        if armed:
            env["HEXDESIGN_PAUSE_AT"] = armed
        log = open(self.out / f"worker-{n:03d}.log", "w")
        proc = subprocess.Popen(self._cmd(n), env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        log.close()
        return _Worker(index, proc, pause, armed, n)

    def _kill(self, w: _Worker, how: str) -> None:
        os.killpg(w.proc.pid, signal.SIGKILL)
        w.proc.wait()
        self.kills.append({"how": how, "after_s": round(time.time() - self.t0, 2)})
        self.log(f"kill -9 #{len(self.kills)} ({how}) at {time.time() - self.t0:.1f} s")

    # ------------------------------------------------------------------ the run
    def run(self, timeout_s: float = 3600) -> dict:
        self._init_tracking()
        self.t0 = time.time()
        self.workers: list[_Worker] = []
        for i in range(self.n_workers):
            self.workers.append(self._spawn(i))
        next_random = self.t0 + self._gap()
        finished = 0
        while finished < len(self.workers):
            if time.time() - self.t0 > timeout_s:
                for w in self.workers:
                    if w.proc.poll() is None:
                        os.killpg(w.proc.pid, signal.SIGKILL)
                raise RuntimeError(f"chaos: the study did not finish in {timeout_s} s (logs in {self.out})")
            time.sleep(0.05)
            finished = 0
            for k, w in enumerate(self.workers):
                if w.proc.returncode is not None and w.proc.returncode == 0:
                    finished += 1
                    continue
                if w.pause_file.exists():
                    self._kill(w, "phase " + w.pause_file.read_text().split()[1])
                    self.workers[k] = self._spawn(w.index)
                elif (rc := w.proc.poll()) is not None and rc != 0:
                    self.unexpected_exits.append(rc)
                    self.log(f"worker exited with {rc}: see {self.out}/worker-*.log")
                    self.workers[k] = self._spawn(w.index)
                elif rc == 0:
                    finished += 1
            if time.time() >= next_random and len(self.kills) + self._armed_count() < self.kills_wanted:
                live = [k for k, w in enumerate(self.workers) if w.proc.poll() is None and w.armed is None and self._in_study(w)]
                if live:
                    k = live[int(self.rng.integers(len(live)))]
                    self._kill(self.workers[k], "random instant")
                    self.workers[k] = self._spawn(self.workers[k].index)
                next_random = time.time() + self._gap()
        wall = time.time() - self.t0
        return {**self.check(), "wall_s": round(wall, 1), "workers": self.n_workers, "kills": len(self.kills),
                "kills_by_how": dict(Counter(k["how"] for k in self.kills)), "unexpected_exits": len(self.unexpected_exits),
                "worker_starts": self.spawned, "delay_s": self.delay_s, "heartbeat_s": self.heartbeat_s,
                "stages": self.stages}

    def _in_study(self, w: _Worker) -> bool:
        """Past its imports and inside the study loop (its progress bar is out): a kill there is a kill in the study."""
        log = self.out / f"worker-{w.number:03d}.log"
        return log.exists() and f"study {STUDY}" in log.read_text(errors="replace")

    def _gap(self) -> float:
        return float(self.rng.uniform(1.0, 4.0))

    def _init_tracking(self) -> None:
        """Create the study and its MLflow experiment and parent run once, before the workers race."""
        import optuna

        from hexdesign.optimize.config import OptimizerConfig
        from hexdesign.optimize.study import open_study

        study = open_study(OptimizerConfig(storage=self.storage, study_name=STUDY))
        if self.tracking:
            from hexdesign.tracking.config import TrackingConfig
            from hexdesign.tracking.mlflow_tracker import MlflowTracker

            MlflowTracker(TrackingConfig(tracking_uri=f"sqlite:///{self.out}/mlflow.db", artifact_root=str(self.out / "mlartifacts")),
                          STUDY, study.user_attrs, study.set_user_attr)
        del optuna

    # ------------------------------------------------------------------ the verdict
    def check(self) -> dict:
        return check_storage(self.storage, STUDY, self.stages, self.out / "mlflow.db" if self.tracking else None)


def check_storage(storage: str, study_name: str, stages: list[dict], mlflow_db: Path | None = None) -> dict:
    """Lost, repeated, orphaned and overshoot of a finished study, from its storage alone."""
    import optuna
    from optuna.trial import TrialState

    trials = optuna.load_study(study_name=study_name, storage=storage).get_trials(deepcopy=False)
    counted = [t for t in trials if t.state == TrialState.COMPLETE or (t.state == TrialState.FAIL and "error" in t.user_attrs)]
    per_stage = Counter(t.user_attrs.get("stage") for t in counted)
    budgets = {s["name"]: s["budget"] for s in stages}
    designs = Counter(tuple(sorted(t.params.items())) for t in counted)
    cma = Counter((t.user_attrs["generation"], t.user_attrs["index"]) for t in counted if "generation" in t.user_attrs)
    slots = Counter((t.user_attrs.get("stage"), t.user_attrs.get("slot")) for t in counted)
    interrupted = [t for t in trials if t.state == TrialState.FAIL and t.user_attrs.get("interrupted")]
    out = {
        "evaluations": len(counted),
        "per_stage": {s: per_stage.get(s, 0) for s in budgets},
        "lost": sum(max(0, b - per_stage.get(s, 0)) for s, b in budgets.items()),
        "repeated": sum(n - 1 for n in designs.values()) + sum(n - 1 for n in cma.values()) + sum(n - 1 for n in slots.values()),
        "orphaned": sum(t.state in (TrialState.RUNNING, TrialState.WAITING) for t in trials),
        "overshoot": sum(max(0, per_stage.get(s, 0) - b) for s, b in budgets.items()) + sum(n for s, n in per_stage.items() if s not in budgets),
        "interrupted_trials": len(interrupted),
        "interrupted_by_stage": dict(Counter(t.user_attrs.get("stage", "?") for t in interrupted)),
        "failed_evaluations": sum(t.state == TrialState.FAIL for t in counted),
    }
    if mlflow_db is not None:
        from mlflow.tracking import MlflowClient

        c = MlflowClient(f"sqlite:///{mlflow_db}")
        runs = c.search_runs([c.get_experiment_by_name("hexdesign").experiment_id], max_results=50000)
        finished = {int(r.data.tags["hexdesign.trial"]) for r in runs if r.info.status == "FINISHED" and "hexdesign.trial" in r.data.tags}
        out["mlflow_runs_left_running"] = sum(r.info.status == "RUNNING" and "hexdesign.trial" in r.data.tags for r in runs)
        out["complete_without_finished_mlflow_run"] = sum(t.state == TrialState.COMPLETE and t.number not in finished for t in counted)
    return out
