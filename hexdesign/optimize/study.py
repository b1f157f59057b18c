"""A persistent, resumable design-optimization study: stages run in order on one optuna study.

Every suggestion is an optuna trial (params x00..x{d-1} in [0, 1]) tagged with its stage and, for
CMA-ES, its generation and index. A killed worker's trials go stale through optuna's heartbeat and
come back as WAITING copies (RetryHeartbeatStaleTrialCallback), so nothing finished is repeated and nothing
interrupted is lost; CMA-ES is rebuilt by replaying its stored generations. Several workers may
share one storage: WAITING trials are handed out atomically by the storage.
"""

from __future__ import annotations

import threading
import warnings
import time
from dataclasses import dataclass

import cma
import sqlalchemy
import numpy as np
import optuna
from optuna.distributions import FloatDistribution
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.trial import TrialState

from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.objective import Outcome

optuna.logging.set_verbosity(optuna.logging.WARNING)
# ask/tell with heartbeats, QMC and stale-trial handling are supported uses; their notices are noise here
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed to be used with Study.optimize")


def param_names(dim: int) -> list[str]:
    return [f"x{i:02d}" for i in range(dim)]


def open_study(cfg: OptimizerConfig, heartbeat_s: int = 60) -> optuna.Study:
    # SQLite: wait for a concurrent writer's lock instead of failing (several workers on one file)
    engine = {"connect_args": {"timeout": 120}} if cfg.storage.startswith("sqlite") else None
    for attempt in range(5):
        try:
            storage = RDBStorage(cfg.storage, engine_kwargs=engine, heartbeat_interval=heartbeat_s, grace_period=2 * heartbeat_s,
                                 heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=3))
            return optuna.create_study(study_name=cfg.study_name, storage=storage, direction="maximize", load_if_exists=True)
        except (optuna.exceptions.DuplicatedStudyError, sqlalchemy.exc.IntegrityError, sqlalchemy.exc.OperationalError):
            time.sleep(0.5 * (attempt + 1))  # another worker created the study or its tables at the same moment
    raise RuntimeError(f"could not open study '{cfg.study_name}' at {cfg.storage}")


def optuna_sampler(stage: StageConfig, n_done: int) -> optuna.samplers.BaseSampler:
    qmc = optuna.samplers.QMCSampler(qmc_type="sobol", scramble=True, seed=stage.seed)
    if stage.kind == "sobol" or (stage.kind in ("gp", "tpe") and n_done < stage.n_startup):
        return qmc
    if stage.kind == "random":
        return optuna.samplers.RandomSampler(seed=stage.seed + n_done)
    if stage.kind == "tpe":
        return optuna.samplers.TPESampler(seed=stage.seed + n_done, n_startup_trials=0)
    return optuna.samplers.GPSampler(seed=stage.seed + n_done, n_startup_trials=0)


class _Heartbeat:
    """Records the heartbeat of running trials (optuna does this itself only inside study.optimize)."""

    def __init__(self, study: optuna.Study, trial_ids: list[int]):
        self.storage, self.ids, self.stop = study._storage, trial_ids, threading.Event()
        self.interval = self.storage.get_heartbeat_interval() or 60
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self.stop.wait(self.interval):
            for i in self.ids:
                self.storage.record_heartbeat(i)

    def __enter__(self):
        for i in self.ids:
            self.storage.record_heartbeat(i)
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join()


@dataclass
class Evaluated:
    number: int
    stage: str
    xi: np.ndarray
    outcome: Outcome


class StudyRunner:
    def __init__(self, objective, cfg: OptimizerConfig, dim: int, tracker=None, on_result=None, heartbeat_s: int = 60):
        cfg.validate()
        self.objective, self.cfg, self.dim = objective, cfg, dim
        self.names = param_names(dim)
        self.dists = {n: FloatDistribution(0.0, 1.0) for n in self.names}
        self.study = open_study(cfg, heartbeat_s)
        self.tracker = tracker
        self.on_result = on_result

    # ------------------------------------------------------------------ bookkeeping
    def trials(self, stage: str | None = None, states=(TrialState.COMPLETE,)) -> list:
        ts = self.study.get_trials(deepcopy=False, states=states)
        return [t for t in ts if stage is None or t.user_attrs.get("stage") == stage]

    def counted(self, stage: str) -> list:
        """Evaluations that count against a stage's budget: completed ones and broken ones."""
        done = self.trials(stage)
        broken = [t for t in self.trials(stage, (TrialState.FAIL,)) if "error" in t.user_attrs]
        return sorted(done + broken, key=lambda t: t.number)

    def best(self):
        ts = self.trials()
        return max(ts, key=lambda t: (t.value, -t.number)) if ts else None

    def stalled(self, stage: StageConfig) -> bool:
        """True when the stage's last `patience` evaluations brought no new study-wide best."""
        if stage.patience <= 0:
            return False
        mine = self.counted(stage.name)
        if len(mine) < stage.patience:
            return False
        cut = mine[-stage.patience].number
        before = [t.value for t in self.trials() if t.number < cut]
        after = [t.value for t in self.trials() if t.number >= cut]
        return bool(before) and (not after or max(after) <= max(before))

    def xi_of(self, trial) -> np.ndarray:
        return np.array([trial.params[n] for n in self.names])

    # ------------------------------------------------------------------ evaluation
    def _evaluate(self, trials: list) -> list[Evaluated]:
        xs = [np.array([t.params[n] for n in self.names]) for t in trials]
        with _Heartbeat(self.study, [t._trial_id for t in trials]):
            runs = [self.tracker.start_evaluation(t.number, t.user_attrs.get("stage"), x) if self.tracker else None
                    for t, x in zip(trials, xs)]
            outcomes = self.objective.evaluate(xs)
        out = []
        for t, x, o, run in zip(trials, xs, outcomes, runs):
            if self.tracker:  # MLflow first: a kill after it leaves a finished run and a retried trial, never a complete trial without its run
                prior = self.best_value()
                best = o.value if prior is None else (prior if o.value is None else max(prior, o.value))
                self.tracker.end_evaluation(run, o, best)
            try:
                for k, v in {"feasible": o.feasible, **({"error": o.error[:2000]} if o.error else {})}.items():
                    t.set_user_attr(k, v)
                if o.value is None:
                    self.study.tell(t, state=TrialState.FAIL)
                else:
                    self.study.tell(t, o.value)
            except optuna.exceptions.UpdateFinishedTrialError:
                # our heartbeat fell behind (an overloaded machine) and the trial was declared stale;
                # its WAITING retry will be evaluated again, so the study stays consistent
                continue
            ev = Evaluated(t.number, t.user_attrs.get("stage"), x, o)
            if self.on_result:
                self.on_result(ev)
            out.append(ev)
        return out

    def best_value(self) -> float | None:
        b = self.best()
        return None if b is None else b.value

    def _ask(self, stage: StageConfig, n: int, sampler) -> list:
        """n trials: WAITING ones first (retries, enqueued CMA-ES points), then the stage's sampler."""
        self.study.sampler = sampler
        trials = []
        for _ in range(n):
            t = self.study.ask(self.dists)
            if "stage" not in t.user_attrs:
                t.set_user_attr("stage", stage.name)
                t.set_user_attr("sampler", type(sampler).__name__)
            trials.append(t)
        return trials

    # ------------------------------------------------------------------ stages
    def run(self) -> None:
        for stage in self.cfg.stages:
            if stage.kind == "cmaes":
                self._run_cmaes(stage)
            else:
                self._run_optuna(stage)

    def _waiting(self, stage: str) -> int:
        return len(self.trials(stage, (TrialState.WAITING,)))

    def _run_optuna(self, stage: StageConfig) -> None:
        while True:
            optuna.storages.fail_stale_trials(self.study)
            n = len(self.counted(stage.name)) + len(self.trials(stage.name, (TrialState.RUNNING,)))
            left = stage.budget - n
            if (left <= 0 and not self._waiting(stage.name)) or self.stalled(stage):
                return
            q = max(1, min(self.cfg.batch_size, left)) if left > 0 else self._waiting(stage.name)
            self._evaluate(self._ask(stage, q, optuna_sampler(stage, len(self.counted(stage.name)))))

    def _cma(self, stage: StageConfig):
        """The CMA-ES state after replaying every stored generation of this stage."""
        key = f"cmaes_x0:{stage.name}"
        x0 = self.study.user_attrs.get(key)
        if x0 is None:
            best = self.best()
            x0 = (self.xi_of(best) if best is not None else np.full(self.dim, 0.5)).tolist()
            self.study.set_user_attr(key, x0)
        opts = {"bounds": [0.0, 1.0], "seed": stage.seed + 1, "verbose": -9}
        if stage.popsize:
            opts["popsize"] = stage.popsize
        es = cma.CMAEvolutionStrategy(x0, stage.sigma0, opts)
        done = {(t.user_attrs["generation"], t.user_attrs["index"]): t for t in self.counted(stage.name) if "generation" in t.user_attrs}
        gen = 0
        while True:
            X = es.ask()
            have = [done.get((gen, k)) for k in range(len(X))]
            if not all(have):
                return es, gen, X, have
            worst = min((t.value for t in have if t.value is not None), default=0.0)
            es.tell([self.xi_of(t) for t in have], [-(t.value if t.value is not None else worst) for t in have])
            gen += 1

    def _run_cmaes(self, stage: StageConfig) -> None:
        while True:
            optuna.storages.fail_stale_trials(self.study)
            if len(self.counted(stage.name)) >= stage.budget or self.stalled(stage):
                return
            es, gen, X, have = self._cma(stage)
            pending = {(t.user_attrs.get("generation"), t.user_attrs.get("index"))
                       for t in self.trials(stage.name, (TrialState.WAITING, TrialState.RUNNING))}
            missing = [k for k, t in enumerate(have) if t is None and (gen, k) not in pending]
            room = stage.budget - len(self.counted(stage.name)) - len(pending)
            for k in missing[:max(room, 0)]:
                self.study.enqueue_trial({n: float(v) for n, v in zip(self.names, np.clip(X[k], 0.0, 1.0))},
                                         user_attrs={"stage": stage.name, "sampler": "cma", "generation": gen, "index": k})
            if not self._waiting(stage.name):
                if room <= 0 and not pending:
                    return
                time.sleep(1.0)  # another worker holds this generation's last points
                continue
            self._evaluate(self._ask(stage, min(self.cfg.batch_size, self._waiting(stage.name)), optuna.samplers.RandomSampler()))
