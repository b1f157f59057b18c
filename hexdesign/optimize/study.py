"""A persistent, resumable design-optimization study: stages run in order on one optuna study.

Every evaluation is an optuna trial (params x00..x{d-1} in [0, 1]) tagged with its stage, its budget
slot and, for CMA-ES, its generation and index. What optuna cannot make atomic across workers (the
budget, the next Sobol index, a CMA-ES generation, who retries a dead worker's design) is decided in
the slot ledger (hexdesign.optimize.ledger), one SQL statement per decision:

- a worker claims budget slot k of a stage before drawing its design, so a stage never runs more
  than its budget and counts only finished work;
- the design is a function of the slot where it can be (Sobol point k, CMA-ES generation k // pop
  index k % pop, a sampler seeded by k), and is stored in the slot before it is evaluated;
- a trial is written in one transaction with its params and tags (no trial without a stage), and its
  outcome is made durable in the slot before it is told; a slot whose owner died (same host: pid
  gone; any host: lease expired) is taken over by one worker: a drawn design is retried with the
  same params, a durable outcome is told, the dead worker's RUNNING trials end FAIL `interrupted`;
- an evaluation cut off before it was judged (Outcome.interrupted) is retried the same way.
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass, fields
from datetime import datetime

import cma
import numpy as np
import optuna
import sqlalchemy
from optuna.distributions import FloatDistribution
from optuna.storages import RDBStorage
from optuna.trial import FrozenTrial, TrialState
from scipy.stats import qmc

from hexdesign.errors import ConfigError
from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.faults import pause_point
from hexdesign.optimize.ledger import Lease, Ledger, Owner, Slot
from hexdesign.optimize.objective import Outcome

log = logging.getLogger(__name__)
optuna.logging.set_verbosity(optuna.logging.WARNING)
# GP/QMC samplers and ask-style trials are supported uses; their notices are noise here
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

MAX_INTERRUPTIONS = 5  # a design interrupted this often (a worker it kills every time) ends FAIL
DATABASES = ("sqlite", "postgresql", "mysql")


def param_names(dim: int) -> list[str]:
    return [f"x{i:02d}" for i in range(dim)]


def open_study(cfg: OptimizerConfig, heartbeat_s: int = 60) -> optuna.Study:
    """The study in an RDB storage (journal files and in-memory storages cannot host the ledger)."""
    scheme = cfg.storage.split(":", 1)[0].split("+", 1)[0]
    if scheme not in DATABASES or ":memory:" in cfg.storage or cfg.storage.rstrip("/") in ("sqlite:", "sqlite:/"):
        raise ConfigError("optimizer.storage", f"must be a database URL such as sqlite:///outputs/study.db or "
                                               f"postgresql://user@host/db (the budget ledger lives there), got '{cfg.storage}'")
    # SQLite: wait for a concurrent writer's lock instead of failing (several workers on one file)
    engine = {"connect_args": {"timeout": 120}} if scheme == "sqlite" else {"pool_pre_ping": True}
    for attempt in range(5):
        try:
            storage = RDBStorage(cfg.storage, engine_kwargs=engine)
            return optuna.create_study(study_name=cfg.study_name, storage=storage, direction="maximize", load_if_exists=True)
        except (optuna.exceptions.DuplicatedStudyError, sqlalchemy.exc.IntegrityError, sqlalchemy.exc.OperationalError,
                optuna.exceptions.StorageInternalError):
            time.sleep(0.5 * (attempt + 1))  # another worker created the study or its tables at the same moment
    raise RuntimeError(f"could not open study '{cfg.study_name}' at {cfg.storage}")


def slot_seed(stage_seed: int, stage_index: int, slot: int = -1) -> int:
    """A seed per (stage, slot): two stages with the same seed, or two slots, never draw alike."""
    return int(np.random.SeedSequence([stage_seed, stage_index, slot + 1]).generate_state(1)[0])


def optuna_sampler(stage: StageConfig, n_done: int, seed: int | None = None) -> optuna.samplers.BaseSampler:
    seed = stage.seed + n_done if seed is None else seed
    if stage.kind == "sobol" or (stage.kind in ("gp", "tpe") and n_done < stage.n_startup):
        return optuna.samplers.QMCSampler(qmc_type="sobol", scramble=True, seed=stage.seed)
    if stage.kind == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if stage.kind == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=0)
    return optuna.samplers.GPSampler(seed=seed, n_startup_trials=0)


def sobol_point(dim: int, seed: int, k: int) -> list[float]:
    """Point k of the scrambled Sobol sequence of `seed` (the same k gives the same point everywhere;
    optuna's QMCSampler draws the same sequence, but takes k from a count that races)."""
    m = max(0, int(np.ceil(np.log2(k + 1))))
    return [float(v) for v in qmc.Sobol(d=dim, scramble=True, seed=seed).random_base2(m)[k]]


@dataclass
class Evaluated:
    number: int
    stage: str
    xi: np.ndarray
    outcome: Outcome


@dataclass
class _Job:
    """One claimed slot on its way through an evaluation."""

    stage: StageConfig
    slot: Slot
    trial_id: int = -1
    number: int = -1
    xi: np.ndarray | None = None
    run: str | None = None


class StudyRunner:
    def __init__(self, objective, cfg: OptimizerConfig, dim: int, tracker=None, on_result=None, heartbeat_s: int = 60):
        cfg.validate()
        if not heartbeat_s > 0:
            raise ConfigError("heartbeat_s", f"must be > 0 seconds, got {heartbeat_s}")
        self.objective, self.cfg, self.dim = objective, cfg, dim
        self.names = param_names(dim)
        self.dists = {n: FloatDistribution(0.0, 1.0) for n in self.names}
        self.study = open_study(cfg, heartbeat_s)
        self.storage = self.study._storage
        self.tracker = tracker
        self.on_result = on_result
        self.heartbeat_s = heartbeat_s
        self.owner = Owner.me()
        self.ledger = Ledger(getattr(self.storage, "_backend", self.storage).engine, f"{self.study._study_id}:{cfg.study_name}", self.owner,
                             grace_s=2.0 * heartbeat_s)
        self.poll_s = min(1.0, heartbeat_s / 4)

    # ------------------------------------------------------------------ bookkeeping
    def trials(self, stage: str | None = None, states=(TrialState.COMPLETE,)) -> list:
        ts = self.study.get_trials(deepcopy=False, states=states)
        return [t for t in ts if stage is None or t.user_attrs.get("stage") == stage]

    def counted(self, stage: str) -> list:
        """Evaluations that count against a stage's budget: completed ones and broken ones."""
        done = self.trials(stage)
        broken = [t for t in self.trials(stage, (TrialState.FAIL,)) if "error" in t.user_attrs]
        return sorted(done + broken, key=lambda t: t.number)

    def feasible(self) -> list:
        """Completed trials of designs that can fly (an infeasible design scores 0 untrained, which
        beats any negative score of a design that can: it is never the study's best)."""
        return [t for t in self.trials() if t.user_attrs.get("feasible", True)]

    def best(self):
        """The best feasible design so far (None while there is none): the study's result, CMA-ES's start."""
        ts = self.feasible()
        return max(ts, key=lambda t: (t.value, -t.number)) if ts else None

    def best_value(self) -> float | None:
        b = self.best()
        return None if b is None else b.value

    def stalled(self, stage: StageConfig) -> bool:
        """True when the stage's last `patience` evaluations brought no new study-wide best."""
        if stage.patience <= 0:
            return False
        mine = self.counted(stage.name)
        if len(mine) < stage.patience:
            return False
        cut = mine[-stage.patience].number
        before = [t.value for t in self.feasible() if t.number < cut]
        after = [t.value for t in self.feasible() if t.number >= cut]
        return bool(before) and (not after or max(after) <= max(before))

    def xi_of(self, trial) -> np.ndarray:
        return np.array([trial.params[n] for n in self.names])

    # ------------------------------------------------------------------ the run
    def run(self) -> None:
        """Claim slots and evaluate them until every stage is finished (also the slots other workers hold)."""
        with Lease(self.ledger, max(0.2, self.heartbeat_s / 2)):
            resumed = self.ledger.has_rows()
            self._check_not_legacy()
            report = self._recover()
            if resumed:
                log.info("resumed study '%s': %d evaluations on record, %d interrupted evaluations to retry, "
                         "%d results recovered, %d orphan trials closed", self.cfg.study_name, report["done"],
                         report["retry"], report["told"], report["orphans"])
            while True:
                jobs = self._claim()
                if jobs is None:
                    break
                if not jobs:
                    time.sleep(self.poll_s)  # the slots left are being evaluated by live workers
                    continue
                self._evaluate(jobs)
            self._recover()  # close what a worker that died meanwhile left behind
        best = self.best()
        log.info("study '%s': every stage finished; %s", self.cfg.study_name,
                 "no feasible design" if best is None else f"best {best.value:.4g} (trial {best.number})")

    def _check_not_legacy(self) -> None:
        if not self.ledger.has_rows() and any("slot" not in t.user_attrs for t in self.trials(states=(TrialState.COMPLETE, TrialState.FAIL))):
            raise ConfigError("optimizer.study_name", f"study '{self.cfg.study_name}' in {self.cfg.storage} was written by a "
                                                      "hexdesign without the budget ledger; start it under a new study_name")

    # ------------------------------------------------------------------ recovery
    def _recover(self) -> dict:
        """Free every slot of a dead owner and close its trials; tell the outcomes made durable."""
        report = {"done": 0, "retry": 0, "told": 0, "orphans": 0}
        running = self.trials(states=(TrialState.RUNNING,))
        for stage in self.cfg.stages:
            slots = self.ledger.slots(stage.name)
            report["done"] += sum(s.state == "done" for s in slots.values())
            for s in slots.values():
                if s.state == "done" or self.ledger.alive(s):
                    continue
                if s.state == "telling":
                    report["told"] += self._tell_recovered(stage, s)
                elif s.owner is None:
                    report["retry"] += 1  # given back by an interrupted evaluation, not retried yet
                elif (t := self.ledger.free(s)) is not None:
                    report["orphans"] += self._close_stale(stage.name, t, running)
                    report["retry"] += 1
            for t in running:  # trials of a claim that was taken over, or of a finished slot
                s = slots.get(t.user_attrs.get("slot", -1)) if t.user_attrs.get("stage") == stage.name else None
                told = (s.outcome or {}).get("trial_id") if s is not None else None  # being told by whoever took it over
                if s is not None and t._trial_id != told and (s.state == "done" or t.user_attrs.get("claim", 0) < s.claims) \
                        and self._interrupt(t._trial_id):
                    report["orphans"] += 1
        return report

    def _interrupt(self, trial_id: int) -> bool:
        try:
            self.storage.set_trial_user_attr(trial_id, "interrupted", True)
            self.storage.set_trial_state_values(trial_id, TrialState.FAIL)
            return True
        except optuna.exceptions.UpdateFinishedTrialError:
            return False

    def _close_stale(self, stage: str, s: Slot, running=None) -> int:
        """End FAIL `interrupted` the RUNNING trials of earlier claims of slot s."""
        running = self.trials(states=(TrialState.RUNNING,)) if running is None else running
        told = (s.outcome or {}).get("trial_id")
        mine = [t for t in running if t.user_attrs.get("stage") == stage and t.user_attrs.get("slot") == s.slot
                and t.user_attrs.get("claim", 0) < s.claims and t._trial_id != told]
        return sum(self._interrupt(t._trial_id) for t in mine)

    def _tell_recovered(self, stage: StageConfig, s: Slot) -> int:
        """A dead worker's durable outcome: tell it (if it was not) and log it, without evaluating again."""
        t = self.ledger.take(s)
        if t is None:
            return 0
        o = s.outcome
        outcome = Outcome(o["value"], o["feasible"], o.get("metrics", {}), o.get("params", {}), o.get("artifacts", {}), o.get("error"))
        job = _Job(stage, t, trial_id=o["trial_id"], number=o["number"], xi=np.array(s.design["xi"]), run=o.get("run"))
        if self.tracker and job.run and not self.tracker.is_ended(job.run):
            self.tracker.end_evaluation(job.run, outcome, self._best_with(outcome))
        log.info("%s: a dead worker's result, recovered", _named(job))
        self._tell(job, outcome)
        self._close_stale(stage.name, t)
        return 1

    # ------------------------------------------------------------------ claiming
    def _claim(self) -> list[_Job] | None:
        """Up to batch_size slots of the first stage with one free; [] when all left are held by live
        workers; None when every stage is finished."""
        earlier_finished = True
        for i, stage in enumerate(self.cfg.stages):
            slots = self.ledger.slots(stage.name)
            stalled = self.stalled(stage)
            done = sum(s.state == "done" for s in slots.values())
            if done >= stage.budget or (stalled and all(s.state == "done" for s in slots.values())):
                continue
            if stage.kind == "cmaes" and not earlier_finished:
                return []  # CMA-ES starts at the best of the stages before it: wait for them
            jobs = self._claim_in(i, stage, slots, stalled)
            if jobs:
                return jobs
            earlier_finished = False
        return None if earlier_finished else []

    def _claim_in(self, i: int, stage: StageConfig, slots: dict[int, Slot], stalled: bool) -> list[_Job]:
        ready = self._cma_ready(stage, slots) if stage.kind == "cmaes" else stage.budget
        jobs: list[_Job] = []
        for s in sorted(slots.values(), key=lambda s: s.slot):  # retries first
            if len(jobs) >= self.cfg.batch_size:
                break
            if s.state == "done" or s.slot >= ready or self.ledger.alive(s):
                continue
            if s.state == "telling":
                self._tell_recovered(stage, s)
                continue
            t = self.ledger.take(s)
            if t is not None:
                self._close_stale(stage.name, t)
                jobs.append(_Job(stage, t))
        k = 0
        while len(jobs) < self.cfg.batch_size and not stalled:
            while k in slots:
                k += 1
            if k >= min(stage.budget, ready):
                break
            s = self.ledger.insert(stage.name, k)
            if s is not None:
                pause_point("claim")
                jobs.append(_Job(stage, s))
            k += 1
        return self._draw(i, jobs)

    # ------------------------------------------------------------------ designs
    def _draw(self, i: int, jobs: list[_Job]) -> list[_Job]:
        """Write each claimed slot's trial with its design: the stored one (a retry), the slot's own
        deterministic point, or the stage sampler's suggestion."""
        out = []
        for job in jobs:
            stage, s = job.stage, job.slot
            if s.interruptions >= MAX_INTERRUPTIONS:
                self._give_up(job)
                continue
            attrs = {"stage": stage.name, "slot": s.slot, "claim": s.claims, "owner": self.owner.token}
            design = s.design
            if design is None and stage.kind == "cmaes":
                design = self._cma_design(stage, s.slot)
            elif design is None and (stage.kind == "sobol" or (stage.kind in ("gp", "tpe") and s.slot < stage.n_startup)):
                design = {"xi": sobol_point(self.dim, stage.seed + i, s.slot), "sampler": "QMCSampler"}
            if design is not None:
                pause_point("ask")
                attrs.update({k: v for k, v in design.items() if k in ("generation", "index")}, sampler=design["sampler"])
                job.trial_id = self._create(attrs, design["xi"])
                stored = self.ledger.set_trial(s, job.trial_id, design)
                if stored is None:
                    raise RuntimeError(f"slot {s.slot} of stage {stage.name}: its design {design['xi']} is another slot's")
            else:
                job.trial_id, design, stored = self._sample(i, stage, s, attrs)
            if not stored:
                self._interrupt(job.trial_id)  # taken over meanwhile (this worker was given up for dead)
                continue
            job.number = self.storage.get_trial_number_from_id(job.trial_id)
            job.xi = np.array(design["xi"])
            out.append(job)
        return out

    def _sample(self, i: int, stage: StageConfig, s: Slot, attrs: dict, tries: int = 5):
        """The stage sampler's suggestion on a trial of its own; a point another slot already holds (two
        workers' GPs found the same maximum) is dropped (FAIL `duplicate`) and drawn again, now with
        the other trial among the sampler's running ones; after `tries`, a uniform random point."""
        for attempt in range(tries + 1):
            sampler = optuna_sampler(stage, s.slot, seed=slot_seed(stage.seed, i, s.slot) + attempt)
            if attempt == tries:
                sampler = optuna.samplers.RandomSampler(seed=slot_seed(stage.seed, i, s.slot) + attempt)
            trial_id = self._create({**attrs, "sampler": type(sampler).__name__}, None)
            design = {"xi": self._suggest(trial_id, sampler), "sampler": type(sampler).__name__}
            stored = self.ledger.set_trial(s, trial_id, design)
            if stored is not None:
                return trial_id, design, stored
            log.info("slot %d of stage %s: the drawn design is another slot's; drawing again", s.slot, stage.name)
            self.storage.set_trial_user_attr(trial_id, "duplicate", True)
            self.storage.set_trial_state_values(trial_id, TrialState.FAIL)
        raise RuntimeError(f"slot {s.slot} of stage {stage.name}: no new design in {tries + 1} draws")

    def _create(self, attrs: dict, xi) -> int:
        """One trial, RUNNING, written in one transaction with its tags (and params when known)."""
        params = {} if xi is None else {n: float(v) for n, v in zip(self.names, xi)}
        template = FrozenTrial(number=-1, state=TrialState.RUNNING, value=None, datetime_start=datetime.now(), datetime_complete=None,
                               params=params, distributions={n: self.dists[n] for n in params}, user_attrs=attrs, system_attrs={},
                               intermediate_values={}, trial_id=-1)
        return self.storage.create_new_trial(self.study._study_id, template_trial=template)

    def _suggest(self, trial_id: int, sampler) -> list[float]:
        self.study.sampler = sampler
        trial = optuna.Trial(self.study, trial_id)
        xi = []
        for j, n in enumerate(self.names):
            xi.append(float(trial.suggest_float(n, 0.0, 1.0)))
            if j == len(self.names) // 2:
                pause_point("ask")
        return xi

    def _give_up(self, job: _Job) -> None:
        """A design interrupted MAX_INTERRUPTIONS times: one FAIL that counts, with the reason."""
        xi = job.slot.design["xi"] if job.slot.design else list(np.full(self.dim, 0.5))
        attrs = {"stage": job.stage.name, "slot": job.slot.slot, "claim": job.slot.claims, "owner": self.owner.token,
                 "sampler": (job.slot.design or {}).get("sampler", "none")}
        job.trial_id = self._create(attrs, xi)
        job.number, job.xi = self.storage.get_trial_number_from_id(job.trial_id), np.array(xi)
        self._finish(job, Outcome(None, error=f"interrupted {job.slot.interruptions} times (the worker died or the job was cancelled each time)"))

    # ------------------------------------------------------------------ CMA-ES
    def _cma_popsize(self, stage: StageConfig) -> int:
        return stage.popsize or 4 + int(3 * np.log(self.dim))

    def _cma_ready(self, stage: StageConfig, slots: dict[int, Slot]) -> int:
        """Slots below this may be claimed: those of the first generation not yet fully done."""
        pop = self._cma_popsize(stage)
        g = 0
        while all(slots.get(k) is not None and slots[k].state == "done" for k in range(g * pop, min((g + 1) * pop, stage.budget))) \
                and (g + 1) * pop < stage.budget:
            g += 1
        return min((g + 1) * pop, stage.budget)

    def _cma_x0(self, stage: StageConfig) -> list[float]:
        def best_so_far():
            best = self.best()
            return (self.xi_of(best) if best is not None else np.full(self.dim, 0.5)).tolist()

        x0 = self.ledger.once(f"cmaes_x0:{stage.name}", best_so_far)
        if self.study.user_attrs.get(f"cmaes_x0:{stage.name}") != x0:
            self.study.set_user_attr(f"cmaes_x0:{stage.name}", x0)
        return x0

    def _cma_design(self, stage: StageConfig, slot: int) -> dict:
        """Generation g = slot // pop: replay the stored generations before it, write g's points once."""
        pop = self._cma_popsize(stage)
        g, k = divmod(slot, pop)
        opts = {"bounds": [0.0, 1.0], "seed": stage.seed + 1, "verbose": -9, "popsize": pop}
        es = cma.CMAEvolutionStrategy(self._cma_x0(stage), stage.sigma0, opts)
        counted = {t.user_attrs["slot"]: t for t in self.counted(stage.name)}
        for j in range(g):
            es.ask()
            points = self.ledger.read_once(f"cmaes_gen:{stage.name}:{j}")
            have = [counted[j * pop + m] for m in range(pop)]
            worst = min((t.value for t in have if t.value is not None), default=0.0)
            es.tell([np.array(p) for p in points], [-(t.value if t.value is not None else worst) for t in have])
        X = es.ask()
        pause_point("generation")
        points = self.ledger.once(f"cmaes_gen:{stage.name}:{g}", lambda: [np.clip(x, 0.0, 1.0).tolist() for x in X])
        return {"xi": points[k], "sampler": "cma", "generation": g, "index": k}

    # ------------------------------------------------------------------ evaluation
    def _evaluate(self, jobs: list[_Job]) -> None:
        if not jobs:
            return
        pause_point("created")
        for job in jobs:
            log.info("%s: evaluating xi=[%s]", _named(job), ",".join(f"{v:.3f}" for v in job.xi))
            job.run = self.tracker.start_evaluation(job.number, job.stage.name, job.xi) if self.tracker else None
        pause_point("mlflow_start")
        pause_point("evaluate")
        outcomes = self.objective.evaluate([job.xi for job in jobs], names=[f"trial-{job.number:04d}" for job in jobs])
        for job, o in zip(jobs, outcomes):
            self._finish(job, o)

    def _best_with(self, o: Outcome) -> float | None:
        prior = self.best_value()
        value = o.value if o.feasible else None  # an infeasible design's 0 is no progress
        return value if prior is None else (prior if value is None else max(prior, value))

    def _finish(self, job: _Job, o: Outcome) -> None:
        if o.interrupted:  # cut off before it was judged: the same design again, by whichever worker comes
            log.warning("%s: interrupted before it was judged (%s); the design will be evaluated again", _named(job), o.error)
            if self.tracker and job.run:
                self.tracker.abandon_evaluation(job.run)
            self._interrupt(job.trial_id)
            self.ledger.release(job.slot)
            return
        # the curves stay out of the ledger row (MLflow has them; a recovered outcome is logged without them)
        durable = {**{f.name: getattr(o, f.name) for f in fields(o) if f.name != "curves"},
                   "trial_id": job.trial_id, "number": job.number, "run": job.run}
        durable["artifacts"] = {k: str(v) for k, v in o.artifacts.items()}
        if not self.ledger.to_telling(job.slot, durable):
            log.warning("%s: another worker took this slot over; its evaluation is the one recorded", _named(job))
            if self.tracker and job.run:  # another worker took this slot over; its retry is the one recorded
                self.tracker.abandon_evaluation(job.run)
            self._interrupt(job.trial_id)
            return
        pause_point("telling")
        if self.tracker and job.run:
            self.tracker.end_evaluation(job.run, o, self._best_with(o))
        pause_point("mlflow_end")
        self._tell(job, o)

    def _tell(self, job: _Job, o: Outcome) -> None:
        try:
            for k, v in {"feasible": o.feasible, **({"error": o.error[:2000]} if o.error else {})}.items():
                self.storage.set_trial_user_attr(job.trial_id, k, v)
            pause_point("tell")
            if o.value is None:
                self.storage.set_trial_state_values(job.trial_id, TrialState.FAIL)
            else:
                self.storage.set_trial_state_values(job.trial_id, TrialState.COMPLETE, [o.value])
        except optuna.exceptions.UpdateFinishedTrialError:
            pass  # told already (a recovering worker and this one raced): the values are the same
        pause_point("told")
        self.ledger.to_done(job.slot)
        log.info("%s: %s", _named(job), _result(o))
        if self.on_result:
            self.on_result(Evaluated(job.number, job.stage.name, job.xi, o))


def _named(job: _Job) -> str:
    return f"trial {job.number} ({job.stage.name}, slot {job.slot.slot})"


def _result(o: Outcome) -> str:
    """An evaluation's result in words: its score, or why it has none."""
    if o.value is None:
        return f"FAIL: {(o.error or 'no value').splitlines()[0]}"
    return f"scored {o.value:.4g}" + ("" if o.feasible else " (infeasible: cannot hover, not trained)")
