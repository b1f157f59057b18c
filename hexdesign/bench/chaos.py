"""The chaos benchmark: workers of one study killed with SIGKILL at random instants and at every
named phase of an evaluation, each restarted at once; then the storage is checked.

Each worker is `python -m hexdesign.apps.optimize experiment=analytic`, one of two variants on one storage:
`stages` (sobol -> gp -> cmaes, one design at a time) or `multifidelity` (batches of 3 designs trained through
halving boundaries, a successive-halving pruner on the Sobol stage and Hyperband on TPE, 60 % of the space
unable to hover and so rejected by feasible_only: the phases `reject`, `rung` and the Sobol stage's `rejection*` are
reached too).
Half the kills land at a random instant (at random points of the study's progress, so each stage gets its
share), half inside a named phase: the worker restarted after a random kill is armed
with HEXDESIGN_PAUSE_AT (hexdesign.optimize.faults), parks there and is killed there. A restart is a spare
worker started beforehand and held at faults.start_gate (imports done, study not opened): it enters the study
the instant it is released, so a loaded machine's slow imports cannot let the study end before its kills. At the end:
lost (budget slots never evaluated), repeated (one design evaluated twice), orphaned (trials left
RUNNING or WAITING), overshoot (evaluations beyond a stage's budget), and for feasible_only's rejected draws of the
Sobol and random slots rejections_repeated (one told twice) and rejections_lost (one never told): all must be 0.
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

from hexdesign.optimize.faults import PHASES, REJECTION_PHASES

STUDY = "chaos"
VARIANTS = ("stages", "multifidelity")
MF_BATCH = 3  # multifidelity: designs asked and trained together
# multifidelity: xi[0] below this cannot hover. The optimum (0.7) lies past the edge, so the best feasible designs sit
# on it and TPE's model-based draws cross it often: 8-13 told rejections in 14 TPE slots without kills (seeds 0-3, 1 and
# 3 workers); at 0.6 it was 2-5, and 0 once under a loaded machine, leaving the `reject` phase untested.
MF_INFEASIBLE_BELOW = 0.9


def variant_phases(variant: str) -> tuple[str, ...]:
    """The named phases a variant's workers pass (each one is killed at)."""
    if variant == "stages":
        return tuple(p for p in PHASES if p not in ("reject", "rung", *REJECTION_PHASES))
    return tuple(p for p in PHASES if p != "generation")  # no CMA-ES stage


def chaos_stages(evaluations: int) -> list[dict]:
    """sobol 40 %, gp 20 %, cmaes 40 % (populations of 8, 4 below 60 evaluations) of the evaluations."""
    sobol, gp = round(0.4 * evaluations), round(0.2 * evaluations)
    return [{"name": "sobol", "kind": "sobol", "budget": sobol, "seed": 0},
            {"name": "gp", "kind": "gp", "budget": gp, "seed": 0},
            {"name": "cmaes", "kind": "cmaes", "budget": evaluations - sobol - gp, "popsize": 8 if evaluations >= 60 else 4,
             "sigma0": 0.2, "seed": 0}]


def multifidelity_stages(evaluations: int) -> list[dict]:
    """sobol 40 % under successive halving, tpe 60 % under Hyperband (its first 4 points Sobol)."""
    sobol = round(0.4 * evaluations)
    return [{"name": "sobol", "kind": "sobol", "budget": sobol, "seed": 0, "pruner": "successive_halving", "reduction_factor": 2},
            {"name": "tpe", "kind": "tpe", "budget": evaluations - sobol, "seed": 0, "n_startup": 4, "pruner": "hyperband",
             "reduction_factor": 2}]


def _stages_override(stages: list[dict]) -> str:
    return "optimizer.stages=[" + ",".join("{" + ", ".join(f"{k}: {v}" for k, v in s.items()) + "}" for s in stages) + "]"


SIGNALS = {"kill": "kill -9", "int": "SIGINT", "mixed": "kill -9 or SIGINT"}  # how a worker is stopped, as the log names it
INT_GRACE_S = 60  # seconds an interrupted worker has to end by itself
PHASE_PATIENCE = 3  # rounds (a batch per worker) the study may finish while an armed worker in it has not reached its phase
SPARES = 2  # workers waiting at the start gate, imports done, for the next restarts


@dataclass
class _Worker:
    index: int
    proc: subprocess.Popen
    pause_file: Path
    armed: str | None
    number: int = 0
    armed_at_done: int | None = None  # slots done when it entered the study: an armed worker that sees `patience` more is killed anyway


@dataclass
class _Spare:
    proc: subprocess.Popen
    number: int
    pause_file: Path
    gate: Path

    def ready(self) -> bool:
        return Path(f"{self.gate}.ready").exists()


class Chaos:
    def __init__(self, storage: str, out: Path, workers: int, evaluations: int, kills: int, seed: int,
                 delay_s: float, heartbeat_s: int, tracking: bool = True, log=print, random_until: float = 0.8, how: str = "kill",
                 variant: str = "stages", phases: tuple[str, ...] | None = None):
        """how: "kill" (SIGKILL to the worker's process group: nothing of it runs on), "int" (SIGINT, Ctrl-C: the
        worker must end by itself within INT_GRACE_S with exit code 130; one that does not counts in bad_interrupts)
        or "mixed" (each stop one of the two, alternating from a random first: both in one run).
        phases: the named phases armed (default: every one the variant's workers pass)."""
        if how not in SIGNALS:
            raise ValueError(f"how must be one of {sorted(SIGNALS)}, got {how!r}")
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {list(VARIANTS)}, got {variant!r}")
        self.how, self.variant = how, variant
        self.phases = tuple(phases) if phases else variant_phases(variant)
        if set(self.phases) - set(variant_phases(variant)):
            raise ValueError(f"the {variant} variant's workers never pass {sorted(set(self.phases) - set(variant_phases(variant)))}")
        self.patience = PHASE_PATIENCE * workers * (MF_BATCH if variant == "multifidelity" else 1)  # in slots done
        self.bad_interrupts: list = []
        self.storage, self.out, self.n_workers, self.kills_wanted = storage, Path(out), workers, kills
        self.stages = chaos_stages(evaluations) if variant == "stages" else multifidelity_stages(evaluations)
        self.rng = np.random.default_rng(seed)
        self.int_first = how == "mixed" and bool(self.rng.integers(2))  # mixed: which signal the alternation starts with
        self.delay_s, self.heartbeat_s, self.tracking, self.log = delay_s, heartbeat_s, tracking, log
        self.random_until = random_until  # random kills up to this fraction of the study: later ones leave no time for the phase kill after them
        self.kills: list[dict] = []
        self.unexpected_exits: list[int] = []
        self.phases_not_reached: list[str] = []
        self.spawned, self.started = 0, 0  # processes launched (spares included), workers released into the study
        self.phases_left = list(self.phases)  # every phase is hit once before any twice
        self.out.mkdir(parents=True, exist_ok=True)

    # ------------------------------------------------------------------ workers
    def _cmd(self, n: int) -> list[str]:
        cmd = [sys.executable, "-m", "hexdesign.apps.optimize", "experiment=analytic", f"optimizer.storage={self.storage}",
               f"optimizer.study_name={STUDY}", f"objective.delay_s={self.delay_s}", f"heartbeat_s={self.heartbeat_s}",
               _stages_override(self.stages), f"hydra.run.dir={self.out}/runs/{n:03d}"]
        if self.variant == "multifidelity":
            cmd += ["objective=fidelity", f"objective.infeasible_below={MF_INFEASIBLE_BELOW}", f"optimizer.batch_size={MF_BATCH}",
                    "optimizer.feasible_only=true"]
        if self.tracking:
            cmd += ["tracking=mlflow", f"tracking.tracking_uri=sqlite:///{self.out}/mlflow.db", f"tracking.artifact_root={self.out}/mlartifacts"]
        return cmd

    def _arm(self, after_random: bool) -> str | None:
        """The phase a restarted worker parks at: the restart after each random kill is armed, so phase
        kills follow the random ones through the study (every phase once before any twice)."""
        if not after_random or len(self.kills) + self._armed_count() >= self.kills_wanted:
            return None
        if not self.phases_left:
            self.phases_left = list(self.phases)
        phase = self.phases_left.pop(int(self.rng.integers(len(self.phases_left))))
        return f"{phase}:1"

    def _armed_count(self) -> int:
        return sum(w.armed is not None and w.proc.poll() is None and not w.pause_file.exists() for w in self.workers)

    def _launch(self) -> _Spare:
        """A worker process held at the start gate until `_spawn` releases it."""
        n = self.spawned
        self.spawned += 1
        spare = _Spare(None, n, self.out / f"pause-{n:03d}", self.out / f"gate-{n:03d}")
        env = {**os.environ, "HEXDESIGN_PAUSE_FILE": str(spare.pause_file), "HEXDESIGN_START_GATE": str(spare.gate)}
        env.pop("HEXDESIGN_PAUSE_AT", None)
        log = open(self.out / f"worker-{n:03d}.log", "w")
        spare.proc = subprocess.Popen(self._cmd(n), env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        log.close()
        return spare

    def _spawn(self, index: int, after_random: bool = False) -> _Worker:
        """Release a spare (one already at the gate if any), armed after a random kill; launch the next spare."""
        ready = [s for s in self.spares if s.ready()]
        spare = (ready or self.spares)[0]
        self.spares.remove(spare)
        self.spares.append(self._launch())
        armed = self._arm(after_random)
        (tmp := Path(f"{spare.gate}.tmp")).write_text(armed or "")
        os.replace(tmp, spare.gate)  # the spare reads its arming only once the gate file is whole
        self.started += 1
        return _Worker(index, spare.proc, spare.pause_file, armed, spare.number)

    def _stop_spares(self) -> None:
        for s in self.spares:
            if s.proc.poll() is None:
                os.killpg(s.proc.pid, signal.SIGKILL)
            s.proc.wait()
        self.spares = []

    def _kill(self, w: _Worker, how: str) -> None:
        held = self._held_by(w.proc.pid)
        if self.how == "mixed":
            sig = "int" if (len(self.kills) % 2 == 0) == self.int_first else "kill"
        else:
            sig = self.how
        if sig == "int":
            os.kill(w.proc.pid, signal.SIGINT)
            try:
                rc = w.proc.wait(timeout=INT_GRACE_S)
            except subprocess.TimeoutExpired:
                os.killpg(w.proc.pid, signal.SIGKILL)
                w.proc.wait()
                rc = "hung"
            if rc != 130:
                self.bad_interrupts.append(rc)
        else:
            os.killpg(w.proc.pid, signal.SIGKILL)
            w.proc.wait()
        stage = held[0] if held else "none held"
        self.kills.append({"how": how, "after_s": round(time.time() - self.t0, 2), "stage": stage, "signal": sig})
        self.log(f"{SIGNALS[sig]} #{len(self.kills)} ({how}, slot of stage {stage}) at {time.time() - self.t0:.1f} s")

    def _ledger(self):
        import sqlalchemy as sa

        if not hasattr(self, "_engine"):
            self._engine = sa.create_engine(self.storage, **({"connect_args": {"timeout": 120}} if self.storage.startswith("sqlite") else {}))
        return self._engine

    def _held_by(self, pid: int) -> list[str]:
        """Stages of the slots the worker holds (claimed or telling) at this instant."""
        import sqlalchemy as sa

        from hexdesign.optimize.ledger import SLOTS

        with self._ledger().connect() as c:
            rows = c.execute(sa.select(SLOTS.c.stage, SLOTS.c.owner).where(SLOTS.c.state != "done", SLOTS.c.owner.is_not(None))).fetchall()
        return [r.stage for r in rows if r.owner.split("|")[1] == str(pid)]

    def _done(self) -> int:
        import sqlalchemy as sa

        from hexdesign.optimize.ledger import SLOTS

        with self._ledger().connect() as c:
            return c.execute(sa.select(sa.func.count()).select_from(SLOTS).where(SLOTS.c.state == "done")).scalar()

    # ------------------------------------------------------------------ the run
    def run(self, timeout_s: float = 3600) -> dict:
        self._init_study()
        self.t0 = time.time()
        self.workers: list[_Worker] = []
        self.spares = [self._launch() for _ in range(self.n_workers + SPARES)]
        for i in range(self.n_workers):
            self.workers.append(self._spawn(i))
        total = sum(st["budget"] for st in self.stages)
        # random kills at random points of the study's progress (done slots), so every stage gets its share
        at = sorted(self.rng.uniform(0.02, self.random_until, size=self.kills_wanted - self.kills_wanted // 2) * total)
        try:
            return self._run(timeout_s, at)
        finally:
            self._stop_spares()

    def _run(self, timeout_s: float, at: list) -> dict:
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
                if w.armed and w.proc.poll() == 0 and not w.pause_file.exists():
                    at.insert(0, self._done() + 1)  # it finished before reaching its phase: a random kill instead
                    w.armed = None
                if w.armed and w.armed_at_done is None and self._in_study(w):
                    w.armed_at_done = self._done()  # its patience starts in the study
                if (w.armed and w.armed_at_done is not None and w.proc.poll() is None and not w.pause_file.exists()
                        and self._done() - w.armed_at_done >= self.patience):
                    self.phases_not_reached.append(w.armed.split(":")[0])  # its phase did not come (no rejection, no rung): now
                    self._kill(w, f"random instant, {w.armed.split(':')[0]} not reached")
                    self.workers[k] = self._spawn(w.index, after_random=True)
                elif w.pause_file.exists():
                    self._kill(w, "phase " + w.pause_file.read_text().split()[1])
                    self.workers[k] = self._spawn(w.index)
                elif (rc := w.proc.poll()) is not None and rc != 0:
                    self.unexpected_exits.append(rc)
                    self.log(f"worker exited with {rc}: see {self.out}/worker-*.log")
                    self.workers[k] = self._spawn(w.index)
                elif rc == 0:
                    finished += 1
            if at and self._done() >= at[0]:
                live = [k for k, w in enumerate(self.workers) if w.proc.poll() is None and w.armed is None and self._in_study(w)]
                if live:
                    at.pop(0)
                    k = live[int(self.rng.integers(len(live)))]
                    self._kill(self.workers[k], "random instant")
                    self.workers[k] = self._spawn(self.workers[k].index, after_random=True)
        wall = time.time() - self.t0
        return {**self.check(), "wall_s": round(wall, 1), "workers": self.n_workers, "kills": len(self.kills),
                "kills_by_how": dict(Counter(k["how"] for k in self.kills)),
                "kills_by_signal": dict(Counter(SIGNALS[k["signal"]] for k in self.kills)),
                "kills_by_stage": dict(Counter(k["stage"] for k in self.kills)), "unexpected_exits": len(self.unexpected_exits),
                "signal": SIGNALS[self.how], "bad_interrupts": self.bad_interrupts, "variant": self.variant,
                "phases_not_reached": self.phases_not_reached,
                "phases_killed": sorted({k["how"][6:] for k in self.kills if k["how"].startswith("phase ")}),
                "worker_starts": self.started, "delay_s": self.delay_s, "heartbeat_s": self.heartbeat_s,
                "stages": self.stages}

    def _in_study(self, w: _Worker) -> bool:
        """Past its imports and inside the study loop (its progress bar is out): a kill there is a kill in the study."""
        log = self.out / f"worker-{w.number:03d}.log"
        return log.exists() and f"study {STUDY}" in log.read_text(errors="replace")

    def _init_study(self) -> None:
        """Create the study, the ledger's tables and the MLflow experiment and parent run once, before the workers race."""
        import optuna

        from hexdesign.optimize.config import OptimizerConfig
        from hexdesign.optimize.ledger import META
        from hexdesign.optimize.study import open_study

        study = open_study(OptimizerConfig(storage=self.storage, study_name=STUDY))
        META.create_all(self._ledger())
        if self.tracking:
            from hexdesign.tracking.config import TrackingConfig
            from hexdesign.tracking.mlflow_tracker import MlflowTracker

            MlflowTracker(TrackingConfig(tracking_uri=f"sqlite:///{self.out}/mlflow.db", artifact_root=str(self.out / "mlartifacts")),
                          STUDY, study.user_attrs, study.set_user_attr)
        del optuna

    # ------------------------------------------------------------------ the verdict
    def check(self) -> dict:
        return check_storage(self.storage, STUDY, self.stages, self.out / "mlflow.db" if self.tracking else None)


def _rejections_verdict(storage: str, study_name: str, trials: list, counted: list, stages: list[dict]) -> dict:
    """The Sobol and random slots' rejected draws (each told as one COMPLETE `rejected` trial, tagged with its slot and
    `draw`): repeated (a draw told twice, or a Sobol index both rejected and evaluated, or rejected twice) and lost (a
    finished slot's draw, `rejected_before` on its design, without its told trial)."""
    import optuna
    from optuna.trial import TrialState

    from hexdesign.optimize.ledger import Owner
    from hexdesign.optimize.study import ledger_of

    told = [t for t in trials if "draw" in t.user_attrs and t.user_attrs.get("rejected") and t.state == TrialState.COMPLETE]
    draws = Counter((t.user_attrs["stage"], t.user_attrs["slot"], t.user_attrs["draw"]) for t in told)
    indices = Counter((t.user_attrs["stage"], t.user_attrs["sobol_index"]) for t in told + counted if "sobol_index" in t.user_attrs)
    ledger = ledger_of(optuna.load_study(study_name=study_name, storage=storage), Owner.me(), grace_s=1.0)
    lost = 0
    for st in stages:
        for s in ledger.slots(st["name"]).values():
            if s.state == "done" and s.design and s.design.get("sampler") in ("QMCSampler", "RandomSampler"):
                lost += sum((st["name"], s.slot, n) not in draws for n in range(int(s.design.get("rejected_before", 0))))
    return {"rejections_repeated": sum(n - 1 for n in draws.values()) + sum(n - 1 for n in indices.values()),
            "rejections_lost": lost}


def check_storage(storage: str, study_name: str, stages: list[dict], mlflow_db: Path | None = None) -> dict:
    """Lost, repeated, orphaned and overshoot of a finished study, from its storage alone."""
    import optuna
    from optuna.trial import TrialState

    from hexdesign.optimize.study import counts_in_budget

    trials = optuna.load_study(study_name=study_name, storage=storage).get_trials(deepcopy=False)
    # rejected: feasible_only's draws that cannot hover, told to the samplers, never evaluated or counted
    counted = [t for t in trials if counts_in_budget(t)]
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
        "pruned": sum(t.state == TrialState.PRUNED for t in counted),
        "duplicate_draws_dropped": sum(bool(t.user_attrs.get("duplicate")) for t in trials),
        "rejected_draws_told": sum(bool(t.user_attrs.get("rejected")) for t in trials),
        **_rejections_verdict(storage, study_name, trials, counted, stages),
    }
    if mlflow_db is not None:
        from mlflow.tracking import MlflowClient

        c = MlflowClient(f"sqlite:///{mlflow_db}")
        runs = c.search_runs([c.get_experiment_by_name("hexdesign").experiment_id], max_results=50000)
        finished = {int(r.data.tags["hexdesign.trial"]) for r in runs if r.info.status == "FINISHED" and "hexdesign.trial" in r.data.tags}
        out["mlflow_runs_left_running"] = sum(r.info.status == "RUNNING" and "hexdesign.trial" in r.data.tags for r in runs)
        out["complete_without_finished_mlflow_run"] = sum(t.state in (TrialState.COMPLETE, TrialState.PRUNED) and t.number not in finished
                                                          for t in counted)
    return out
