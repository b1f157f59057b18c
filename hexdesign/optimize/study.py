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
- an evaluation cut off before it was judged (Outcome.interrupted) is retried the same way, from its last
  halving checkpoint; a slot interrupted MAX_INTERRUPTIONS times in a row without a checkpoint further
  than any of its attempts kept before (the objective's `on_saved(stages_done)`) ends FAIL and counts.

With optimizer.feasible_only (the default) every design is checked for hover (after repair, in
milliseconds) where its slot's design is drawn, and only one that passes is stored and evaluated:
Random by rejection from the slot's own generator, Sobol by rejection with the index taken from a
per-stage counter of the ledger (compare-and-swap: no index is drawn twice) and reserved for the slot's try in
the same transaction (a retry tests the same points), GP and TPE by asking the sampler again, CMA-ES by drawing
an infeasible candidate again inside the generation's one computation (as pycma's ask_and_eval does).
Each rejected draw of the Random, Sobol, GP and TPE stages (and of a GP/TPE stage's Sobol starts) is told as a
COMPLETE trial marked `rejected`, infeasible, with the constraint `hover` = 1 and the worst feasible value so
far (optuna's constrained GP and c-TPE of any later stage then avoid the region; every told trial carries
`hover`); a Sobol or random slot's are tagged with the stage, sampler, slot, `draw` (the slot's n-th try) and
`sobol_index`, and told exactly once whoever draws them and whenever a worker dies: the trial is written RUNNING,
the ledger's write-once record `rejection:<stage>:<slot>:<draw>` names it the draw's one trial (with its value),
then it is told; whoever closes a dead claim's RUNNING trials tells a recorded one and adopts one not yet
recorded (the same point: the draw is deterministic) instead of ending it `interrupted`, and a trial that lost
the record (a worker given up for dead that went on) ends FAIL `interrupted`, never `rejected`. (A model stage's
rejection is a trial of the sampler's own suggestion: killed before it is told, it ends FAIL `interrupted` and the
sampler is asked again.) Rejected draws are counted on the slot (its design's `rejected_before`), in the summary and
in MLflow, never in a budget; rejected trials are never counted, best, in history.csv or told to CMA-ES. A study
from before the Sobol and random rejections were trials resumes: its finished slots keep theirs counted only.
"""

from __future__ import annotations

import inspect
import logging
import time
import warnings
from dataclasses import dataclass
from datetime import datetime

import cma
import numpy as np
import optuna
import sqlalchemy
from optuna.distributions import FloatDistribution
from optuna.storages import RDBStorage
from optuna.trial import FrozenTrial, TrialState
from scipy.stats import qmc

from hexdesign import interrupts
from hexdesign.errors import ConfigError
from hexdesign.files import machine_refused_write
from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.faults import pause_point
from hexdesign.optimize.ledger import Lease, Ledger, Owner, Slot
from hexdesign.optimize.objective import Outcome
from hexdesign.optimize.rungs import check_rungs, make_pruner, rung_study
from hexdesign.optimize.stages import STAGE_KINDS, sobol_sampler

log = logging.getLogger(__name__)
optuna.logging.set_verbosity(optuna.logging.WARNING)
# GP/QMC samplers and ask-style trials are supported uses; their notices are noise here
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

MAX_INTERRUPTIONS = 5  # a design interrupted this often in a row without a new checkpoint (a worker it kills every time) ends FAIL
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


def counts_in_budget(t: FrozenTrial) -> bool:
    """An evaluation that counts against its stage's budget: completed, pruned or broken (FAIL with an `error`);
    never a rejected draw (feasible_only) or an interrupted, duplicate or given-up trial without an error."""
    if t.user_attrs.get("rejected"):
        return False
    return t.state in (TrialState.COMPLETE, TrialState.PRUNED) or (t.state == TrialState.FAIL and "error" in t.user_attrs)


def ledger_of(study: optuna.Study, owner: Owner, grace_s: float) -> Ledger:
    """The budget ledger of an RDB-stored study, in the study's own database."""
    storage = study._storage
    return Ledger(getattr(storage, "_backend", storage).engine, f"{study._study_id}:{study.study_name}", owner, grace_s=grace_s)


def slot_seed(stage_seed: int, stage_index: int, slot: int = -1) -> int:
    """A seed per (stage, slot): two stages with the same seed, or two slots, never draw alike."""
    return int(np.random.SeedSequence([stage_seed, stage_index, slot + 1]).generate_state(1)[0])


def optuna_sampler(stage: StageConfig, n_done: int, seed: int | None = None) -> optuna.samplers.BaseSampler:
    """The sampler of the stage's kind (hexdesign.optimize.stages) for its slot n_done."""
    seed = stage.seed + n_done if seed is None else seed
    kind = STAGE_KINDS.get(stage.kind)
    return sobol_sampler(stage) if kind.sobol_slot(stage, n_done) else kind.sampler(stage, seed)


CONSTRAINT = "constraints:hover"  # optuna's constraint key (Trial.set_constraint): <= 0 feasible


def run_epochs(s: Slot) -> int:
    """Run-epochs a finished slot's evaluation trained (0 when its objective does not say)."""
    return int(((s.outcome or {}).get("metrics") or {}).get("run_epochs", 0))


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


clock = time.monotonic  # the deadline's clock (a module attribute: tests replace it)


class StudyRunner:
    def __init__(self, objective, cfg: OptimizerConfig, dim: int, tracker=None, on_result=None, heartbeat_s: int = 60,
                 feasible=None, deadline: float | None = None):
        """feasible: xi -> bool, the hover check of feasible_only (default: the objective's `feasible_design`).
        deadline: a `clock()` instant (stop_after_s): no batch starts past it, nor one that at the per-design pace of
        this worker's slowest batch would end past it; run() then returns with `paused` set (_out_of_time)."""
        cfg.validate()
        if not heartbeat_s > 0:
            raise ConfigError("heartbeat_s", f"must be > 0 seconds, got {heartbeat_s}")
        self.feasible_design = feasible if feasible is not None else getattr(objective, "feasible_design", None)
        if cfg.feasible_only:
            if self.feasible_design is None:
                raise ConfigError("optimizer.feasible_only", f"{type(objective).__name__} has no hover check to propose feasible "
                                                             "designs with; set optimizer.feasible_only=false")
            self._probe(cfg, dim)
        self.pruners = {}
        for i, st in enumerate(cfg.stages):
            if st.pruner != "none":
                if not hasattr(objective, "rung_steps"):
                    raise ConfigError(f"optimizer.stages[{i}].pruner", f"{type(objective).__name__} cannot stop a design at a "
                                                                       "halving boundary; set pruner=none")
                if check_rungs(st, objective.rung_steps(), objective.final_step(), f"optimizer.stages[{i}]"):
                    self.pruners[st.name] = make_pruner(st, objective.rung_steps(), objective.final_step())
                else:
                    log.warning("stage '%s': the evaluation has no halving boundary, so its pruner stops no design", st.name)
        self.objective, self.cfg, self.dim = objective, cfg, dim
        self._tells_saves = "on_saved" in inspect.signature(objective.evaluate).parameters
        self.names = param_names(dim)
        self.dists = {n: FloatDistribution(0.0, 1.0) for n in self.names}
        self.study = open_study(cfg, heartbeat_s)
        self.storage = self.study._storage
        self.tracker = tracker
        self.on_result = on_result
        self.software_id: str | None = None  # the package set each told trial names (run_study sets it: provenance)
        self.heartbeat_s = heartbeat_s
        self.owner = Owner.me()
        self.ledger = ledger_of(self.study, self.owner, grace_s=2.0 * heartbeat_s)
        self.poll_s = min(1.0, heartbeat_s / 4)
        self.deadline, self.paused = deadline, False
        # a study keeps the feasible_only it was started with (its trials' constraints must agree)
        started = self.ledger.once("feasible_only", lambda: bool(cfg.feasible_only) and not self.ledger.has_rows())
        if started != cfg.feasible_only:
            log.warning("study '%s' was started with optimizer.feasible_only=%s: it goes on so", cfg.study_name, str(started).lower())
        self.feasible_only = started
        self._refuse_other_stages(cfg)

    def _refuse_other_stages(self, cfg: OptimizerConfig) -> None:
        """A study goes on with the stages it was started with, and may add stages after them (a CMA-ES stage after
        BO, another budget): `experiment=analytic optimizer=tpe` after `experiment=analytic` put a TPE stage at
        index 0 of study 'analytic', whose Sobol start drew the old Sobol stage's points (a traceback). Refused,
        naming both lists (stored on a study's first run; a study from before that stores the current one)."""
        now = [[st.name, st.kind] for st in cfg.stages]
        started = self.ledger.once("stages", lambda: now)

        def text(stages):
            return ", ".join(f"{n} ({k})" for n, k in stages)
        if now[:len(started)] != started:
            raise ConfigError("optimizer.stages", f"study '{cfg.study_name}' in {cfg.storage} was started with the stages {text(started)}; "
                                                  f"this run has {text(now)}: give another optimizer.study_name (or storage) for "
                                                  "other stages, or the study's own (more may follow them)")
        for i, (name, kind) in enumerate(now[len(started):], start=len(started)):  # a stage added by a later run keeps
            first = self.ledger.once(f"stage:{name}", lambda i=i, kind=kind: [i, kind])  # its place and kind too
            if first != [i, kind]:
                raise ConfigError(f"optimizer.stages[{i}]", f"stage '{name}' was added to study '{cfg.study_name}' as {first[1]} at "
                                                            f"stages[{first[0]}]; this run has it as {kind} at stages[{i}]: give "
                                                            "another name for another stage")

    def _probe(self, cfg: OptimizerConfig, dim: int) -> None:
        """Refuse, before anything is written, a design space where max_rejections draws find no design that hovers
        (a design that fails to build counts as one that may: its evaluation records why, as `_passes` has it)."""
        rng = np.random.default_rng(0)
        if not any(self._passes(rng.random(dim)) for _ in range(cfg.max_rejections)):
            raise ConfigError("optimizer.feasible_only", f"none of {cfg.max_rejections} random designs passes the hover check: "
                                                         "this design space cannot hover; set optimizer.feasible_only=false "
                                                         "to evaluate them anyway, or raise optimizer.max_rejections")

    def _passes(self, xi) -> bool:
        """The hover check, leaving numpy's global generator as it found it (CMA-ES draws from it);
        a design that fails to build passes, so that its evaluation records the error."""
        state = np.random.get_state()
        try:
            return bool(self.feasible_design(np.asarray(xi, float)))
        except Exception:  # noqa: BLE001 - reported by the evaluation
            return True
        finally:
            np.random.set_state(state)

    def _too_many_rejections(self, stage: StageConfig) -> ConfigError:
        return ConfigError("optimizer.max_rejections", f"stage '{stage.name}' ({stage.kind}) drew {self.cfg.max_rejections} designs "
                                                       "in a row that cannot hover; raise optimizer.max_rejections, widen the "
                                                       "stage (cmaes: sigma0) or set optimizer.feasible_only=false")

    # ------------------------------------------------------------------ bookkeeping
    def trials(self, stage: str | None = None, states=(TrialState.COMPLETE,)) -> list:
        ts = self.study.get_trials(deepcopy=False, states=states)
        return [t for t in ts if (stage is None or t.user_attrs.get("stage") == stage) and not t.user_attrs.get("rejected")]

    def running(self) -> list:
        """Every RUNNING trial, rejected draws included (one whose worker died while telling its rejection)."""
        return self.study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))

    def counted(self, stage: str) -> list:
        """Evaluations that count against a stage's budget (counts_in_budget), in trial order."""
        ts = self.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL))
        return sorted((t for t in ts if t.user_attrs.get("stage") == stage and counts_in_budget(t)), key=lambda t: t.number)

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

    def search_report(self) -> dict:
        """Per stage: the draws rejected as unable to hover (never in a budget), the designs a pruner stopped,
        the run-epochs trained (GPU-epochs: epochs summed over every run of every design)."""
        slots = {st.name: self.ledger.slots(st.name).values() for st in self.cfg.stages}
        return {"feasible_only": self.feasible_only,
                "n_rejected": {n: sum(int((s.design or {}).get("rejected_before", 0)) for s in v if s.state == "done") for n, v in slots.items()},
                "n_pruned": {st.name: len(self.trials(st.name, (TrialState.PRUNED,))) for st in self.cfg.stages},
                "run_epochs": {n: sum(run_epochs(s) for s in v if s.state == "done") for n, v in slots.items()}}

    def spent(self, stage: StageConfig, slots: dict[int, Slot]) -> bool:
        """True when the stage's finished evaluations trained its budget_epochs: no new design starts."""
        return stage.budget_epochs > 0 and sum(run_epochs(s) for s in slots.values() if s.state == "done") >= stage.budget_epochs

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
            per_design = None  # seconds per design of this worker's slowest batch so far, its claim and draws included
            while True:
                interrupts.check()  # a Ctrl-C whose KeyboardInterrupt was swallowed (hexdesign.interrupts)
                t0 = clock()
                if self._out_of_time(per_design):
                    self.paused = not all(self._finished(st, self.ledger.slots(st.name)) for st in self.cfg.stages)
                    break
                jobs = self._claim()
                if jobs is None:
                    break
                if not jobs:
                    time.sleep(self.poll_s)  # the slots left are being evaluated by live workers
                    continue
                if self.deadline is not None and clock() >= self.deadline:  # the claim itself (a GP's fit) ran past it
                    self._give_back(jobs, "the draw of this batch ended past this worker's time budget")
                    self.paused = True
                    break
                self._evaluate(jobs)
                pace = (clock() - t0) / len(jobs)
                per_design = pace if per_design is None else max(per_design, pace)
            self._recover()  # close what a worker that died meanwhile left behind
            if not self.paused and hasattr(self.objective, "discard_checkpoints"):  # every slot done: a given-up batch's checkpoint is not needed
                self.objective.discard_checkpoints()
        best = self.best()
        best_text = "no feasible design" if best is None else f"best {best.value:.4g} (trial {best.number})"
        if self.paused:
            log.info("study '%s': paused at its time budget (stop_after_s); %s; the same command resumes", self.cfg.study_name, best_text)
        else:
            log.info("study '%s': every stage finished; %s", self.cfg.study_name, best_text)

    def _out_of_time(self, per_design: float | None) -> bool:
        """Past the deadline, or a full batch at the per-design pace of this worker's slowest batch so far would end
        past it (a short batch at a stage's end, or designs that could not hover, do not make the next look cheap)."""
        if self.deadline is None:
            return False
        now = clock()
        need = None if per_design is None else per_design * self.cfg.batch_size
        if now < self.deadline and (need is None or now + need <= self.deadline):
            return False
        pace = "" if need is None else f"; a batch of {self.cfg.batch_size} takes about {need:.1f} s here"
        log.info("%.1f s left of this worker's time budget%s: no new batch", max(0.0, self.deadline - now), pace)
        return True

    def _give_back(self, jobs: list[_Job], why: str) -> None:
        """Claimed slots returned unevaluated: their trials end FAIL `interrupted`, their designs wait in the ledger."""
        log.info("%s: giving back %d claimed slot(s) unevaluated", why, len(jobs))
        for job in jobs:
            self._interrupt(job.trial_id)
            self.ledger.release(job.slot, interrupted=False)

    def _check_not_legacy(self) -> None:
        if not self.ledger.has_rows() and any("slot" not in t.user_attrs for t in self.trials(states=(TrialState.COMPLETE, TrialState.FAIL))):
            raise ConfigError("optimizer.study_name", f"study '{self.cfg.study_name}' in {self.cfg.storage} was written by a "
                                                      "hexdesign without the budget ledger; convert it (python -m hexdesign.optimize.migrate "
                                                      f"--storage {self.cfg.storage} --study {self.cfg.study_name} --to <new storage>) or "
                                                      "start it under a new study_name")

    # ------------------------------------------------------------------ recovery
    def _recover(self) -> dict:
        """Free every slot of a dead owner and close its trials; tell the outcomes made durable."""
        report = {"done": 0, "retry": 0, "told": 0, "orphans": 0}
        running = self.running()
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
                        and self._close(t):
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
        """End FAIL `interrupted` the RUNNING trials of earlier claims of slot s (a rejected draw's trial is told: _close)."""
        running = self.running() if running is None else running
        told = (s.outcome or {}).get("trial_id")
        mine = [t for t in running if t.user_attrs.get("stage") == stage and t.user_attrs.get("slot") == s.slot
                and t.user_attrs.get("claim", 0) < s.claims and t._trial_id != told]
        return sum(self._close(t) for t in mine)

    def _tell_recovered(self, stage: StageConfig, s: Slot) -> int:
        """A dead worker's durable outcome: tell it (if it was not) and log it, without evaluating again."""
        t = self.ledger.take(s)
        if t is None:
            return 0
        o = s.outcome
        outcome = Outcome.from_dict(o)
        job = _Job(stage, t, trial_id=o["trial_id"], number=o["number"], xi=np.array(s.design["xi"]), run=o.get("run"))
        if self.tracker and job.run and not self.tracker.is_ended(job.run):
            self.tracker.end_evaluation(job.run, outcome, self._best_with(outcome))
        log.info("%s: a dead worker's result, recovered", _named(job))
        self._tell(job, outcome, o.get("software"))  # the package set of the worker that evaluated it
        self._close_stale(stage.name, t)
        return 1

    # ------------------------------------------------------------------ claiming
    def _claim(self) -> list[_Job] | None:
        """Up to batch_size slots of the first stage with one free; [] when all left are held by live
        workers; None when every stage is finished."""
        earlier_finished = True
        for i, stage in enumerate(self.cfg.stages):
            slots = self.ledger.slots(stage.name)
            stalled = self.stalled(stage) or self.spent(stage, slots)
            if self._finished(stage, slots, stalled):
                continue
            if stage.kind == "cmaes" and not earlier_finished:
                return []  # CMA-ES starts at the best of the stages before it: wait for them
            jobs = self._claim_in(i, stage, slots, stalled)
            if jobs:
                return jobs
            earlier_finished = False
        return None if earlier_finished else []

    def _finished(self, stage: StageConfig, slots: dict[int, Slot], stalled: bool | None = None) -> bool:
        """The stage evaluated its budget, or stopped early (patience, GPU-epochs) with no slot still out."""
        if stalled is None:
            stalled = self.stalled(stage) or self.spent(stage, slots)
        done = sum(s.state == "done" for s in slots.values())
        return done >= stage.budget or (stalled and all(s.state == "done" for s in slots.values()))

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
                self._give_up(i, job)
                continue
            attrs = {"stage": stage.name, "slot": s.slot, "claim": s.claims, "owner": self.owner.token}
            design = s.design
            if design is None and stage.kind == "cmaes":
                design = self._cma_design(stage, s.slot)
            elif design is None and STAGE_KINDS.get(stage.kind).sobol_slot(stage, s.slot):
                design = self._sobol_design(i, stage, s) if self.feasible_only else \
                    {"xi": sobol_point(self.dim, stage.seed + i, s.slot), "sampler": "QMCSampler"}
            elif design is None and stage.kind == "random" and self.feasible_only:
                design = self._random_design(i, stage, s)
            if design is not None:
                pause_point("ask")
                attrs.update({k: v for k, v in design.items() if k in ("generation", "index", "sobol_index", "rejected_before")},
                             sampler=design["sampler"])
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

    def _drawn_in_slot(self, stage: StageConfig, slot: int) -> bool:
        """feasible_only: the slot's design is drawn by rejection here (Sobol points, the slot's own generator), its
        rejected draws stored as trials by _record_rejection; False for a sampler's suggestion and CMA-ES."""
        return self.feasible_only and (STAGE_KINDS.get(stage.kind).sobol_slot(stage, slot) or stage.kind == "random")

    def _sobol_design(self, i: int, stage: StageConfig, s: Slot) -> dict:
        """The next Sobol points of the stage's counter until one hovers (each index drawn once, by one worker); the
        slot's n-th try keeps its index in the ledger, so a retry of the slot tests the same points. Each point that
        cannot hover is told as a rejected trial (_record_rejection), once whoever draws it."""
        for rejected in range(self.cfg.max_rejections):
            k = self.ledger.reserve_index(f"sobol:{stage.name}", f"sobol:{stage.name}:{s.slot}:{rejected}")
            xi = sobol_point(self.dim, stage.seed + i, k)
            if self._passes(xi):
                return {"xi": xi, "sampler": "QMCSampler", "sobol_index": k, "rejected_before": rejected}
            self._record_rejection(stage, s, rejected, xi, {"sampler": "QMCSampler", "sobol_index": k})
        raise self._too_many_rejections(stage)

    def _random_design(self, i: int, stage: StageConfig, s: Slot) -> dict:
        """Uniform points of the slot's own generator until one hovers (a retry of the slot draws the same); each one
        that cannot hover is told as a rejected trial (_record_rejection)."""
        rng = np.random.default_rng(slot_seed(stage.seed, i, s.slot))
        for rejected in range(self.cfg.max_rejections):
            xi = rng.random(self.dim).tolist()
            if self._passes(xi):
                return {"xi": xi, "sampler": "RandomSampler", "rejected_before": rejected}
            self._record_rejection(stage, s, rejected, xi, {"sampler": "RandomSampler"})
        raise self._too_many_rejections(stage)

    # ------------------------------------------------------------------ rejected draws of the Sobol and random stages
    @staticmethod
    def _rejection_key(stage: str, slot: int, draw: int) -> str:
        """The ledger's record (hexdesign_once) of draw `draw` of a slot that could not hover: the one trial told for it."""
        return f"rejection:{stage}:{slot}:{draw}"

    def _rejection_value(self) -> float:
        """The value a rejected draw is told with: the worst feasible value so far (0 while there is none)."""
        values = [t.value for t in self.feasible()]
        return min(values) if values else 0.0

    def _record_rejection(self, stage: StageConfig, s: Slot, draw: int, xi, tags: dict) -> None:
        """Draw `draw` of slot s cannot hover: told exactly once, whoever draws it and whenever a worker dies, as a
        COMPLETE trial marked `rejected` (as a model stage's rejection, _reject). The trial is written RUNNING with its
        point and tags (`draw` included), then the ledger's write-once record names the draw's one trial and value
        (the first worker to write it wins), then that trial is told. A worker killed before the record leaves a
        RUNNING trial that whoever closes it adopts as the draw's (`_close`: the same point, drawn deterministically);
        killed after it, the recorded trial is told by whoever comes next (the retry of the slot, or `_close`); a
        trial that lost the record (two workers on one slot: one was given up for dead) ends FAIL `interrupted`,
        never `rejected`."""
        key = self._rejection_key(stage.name, s.slot, draw)
        pause_point("rejection")
        record = self.ledger.peek(key)
        if record is None:
            attrs = {"stage": stage.name, "slot": s.slot, "claim": s.claims, "owner": self.owner.token, "draw": draw, **tags}
            trial_id = self._create(attrs, xi)
            pause_point("rejection_trial")
            record = self.ledger.once(key, lambda: {"trial_id": trial_id, "value": self._rejection_value()})
            if record["trial_id"] != trial_id:
                self._interrupt(trial_id)  # another worker's trial is the draw's
        pause_point("rejection_recorded")
        self._tell_rejection(record)

    def _tell_rejection(self, record: dict) -> None:
        """Tell the recorded trial of a rejected draw (again: a trial told already is left as it is)."""
        trial_id = record["trial_id"]
        try:
            self.storage.set_trial_user_attr(trial_id, "rejected", True)
            pause_point("rejection_tell")  # killed here, the trial is RUNNING, rejected and recorded: whoever comes tells it
            self.storage.set_trial_user_attr(trial_id, "feasible", False)
            self.storage.set_trial_system_attr(trial_id, CONSTRAINT, 1.0)
            self.storage.set_trial_state_values(trial_id, TrialState.COMPLETE, [record["value"]])
        except optuna.exceptions.UpdateFinishedTrialError:
            state = self.storage.get_trial(trial_id).state
            if state != TrialState.COMPLETE:  # never: only unrecorded trials are ended otherwise
                log.warning("the rejected draw's trial %d ended %s, not COMPLETE", trial_id, state.name)

    def _close(self, t: FrozenTrial) -> bool:
        """End a RUNNING trial of a dead or superseded claim: FAIL `interrupted` (True), but the trial of a rejected draw
        (`draw`) is told instead: the draw's recorded trial, or, when the draw has none yet, this one, now recorded."""
        if "draw" in t.user_attrs and "stage" in t.user_attrs and "slot" in t.user_attrs:
            key = self._rejection_key(t.user_attrs["stage"], t.user_attrs["slot"], t.user_attrs["draw"])
            record = self.ledger.once(key, lambda: {"trial_id": t._trial_id, "value": self._rejection_value()})
            if record["trial_id"] == t._trial_id:
                log.info("trial %d: a dead worker's rejected draw, told", t.number)
                self._tell_rejection(record)
                return False
        return self._interrupt(t._trial_id)

    def _sample(self, i: int, stage: StageConfig, s: Slot, attrs: dict, tries: int = 5):
        """The stage sampler's suggestion on a trial of its own; a point another slot already holds (two
        workers' GPs found the same maximum) is dropped (FAIL `duplicate`) and drawn again, now with
        the other trial among the sampler's running ones; after `tries`, a uniform random point.
        feasible_only: a point that cannot hover is told as a rejected trial and the sampler asked again."""
        if self.feasible_only:
            self._check_constrained()
        attempt = rejected = 0
        for duplicates in range(tries + 1):
            while True:
                try:
                    sampler = optuna_sampler(stage, s.slot, seed=slot_seed(stage.seed, i, s.slot) + attempt)
                except Exception as e:  # noqa: BLE001 - a plugin's stage kind: its failure, named
                    raise self._stage_failed(i, stage, None, e) from e
                if duplicates == tries:
                    sampler = optuna.samplers.RandomSampler(seed=slot_seed(stage.seed, i, s.slot) + attempt)
                attempt += 1
                trial_id = self._create({**attrs, "sampler": type(sampler).__name__}, None)
                design = {"xi": self._suggested(i, stage, trial_id, sampler), "sampler": type(sampler).__name__}
                if not self.feasible_only:
                    break
                if self._passes(design["xi"]):
                    design["rejected_before"] = rejected
                    self.storage.set_trial_user_attr(trial_id, "rejected_before", rejected)
                    break
                self._reject(trial_id)
                rejected += 1
                if rejected >= self.cfg.max_rejections:
                    raise self._too_many_rejections(stage)
            stored = self.ledger.set_trial(s, trial_id, design)
            if stored is not None:
                return trial_id, design, stored
            log.info("slot %d of stage %s: the drawn design is another slot's; drawing again", s.slot, stage.name)
            self.storage.set_trial_user_attr(trial_id, "duplicate", True)
            self.storage.set_trial_state_values(trial_id, TrialState.FAIL)
        raise RuntimeError(f"slot {s.slot} of stage {stage.name}: no new design in {tries + 1} draws")

    def _suggested(self, i: int, stage: StageConfig, trial_id: int, sampler) -> list[float]:
        """The sampler's point, checked: optuna stores whatever a sampler returns, so a plugin's point outside [0, 1]
        (or not finite) was evaluated, scored and took a budget slot, and a sampler that raised was a traceback."""
        try:
            xi = self._suggest(trial_id, sampler)
        except (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.StorageInternalError):
            raise  # the storage's, not the stage's
        except Exception as e:  # noqa: BLE001 - the stage's sampler (a plugin's, or optuna's own): named
            raise self._stage_failed(i, stage, trial_id, e) from e
        bad = next(((j, v) for j, v in enumerate(xi) if not 0.0 <= v <= 1.0), None)  # NaN fails the comparison too
        if bad is not None:
            raise self._stage_failed(i, stage, trial_id, None, f"its sampler proposed {self.names[bad[0]]} = {bad[1]!r}, outside [0, 1] "
                                                              f"(a design is a point of the unit cube)")
        return xi

    def _stage_failed(self, i: int, stage: StageConfig, trial_id: int | None, e: Exception | None, what: str = ""):
        """The RunFailedError (one line, exit 1) for a stage's sampler that failed; its trial ends FAIL, never counted
        (no `error`: the same command, the stage fixed, draws the slot again)."""
        from hexdesign.errors import RunFailedError

        if e is not None:
            import traceback

            frame = traceback.extract_tb(e.__traceback__)[-1]
            if frame.filename == getattr(optuna.distributions, "__file__", None):  # optuna's check of a suggested value (NaN)
                what = f"its sampler proposed a value optuna refuses: {e}"
            else:
                what = f"its sampler failed: {type(e).__name__}: {e} ({frame.filename}:{frame.lineno})"
            log.debug("stage %s's sampler failed", stage.name, exc_info=e)
        if trial_id is not None:
            self.storage.set_trial_user_attr(trial_id, "stage_failed", what)
            self.storage.set_trial_state_values(trial_id, TrialState.FAIL)
        return RunFailedError(f"optimizer.stages[{i}] '{stage.name}' (kind {stage.kind}): {what}")

    def _check_constrained(self) -> None:
        """optuna's constrained samplers need the constraint on every completed trial."""
        missing = [t.number for t in self.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)) if CONSTRAINT not in t.system_attrs]
        if missing:
            raise ConfigError("optimizer.feasible_only", f"study '{self.cfg.study_name}' has completed trials without the hover "
                                                         f"constraint (trial {missing[0]}, ...); resume it with optimizer.feasible_only=false")

    def _reject(self, trial_id: int) -> None:
        """A suggestion that cannot hover, told to the samplers as COMPLETE, infeasible (constraint 1), with
        the worst feasible value so far (no cliff of zeros for the GP's model of the objective)."""
        value = self._rejection_value()
        self.storage.set_trial_user_attr(trial_id, "rejected", True)
        pause_point("reject")  # killed here, the trial is RUNNING and rejected: recovery ends it like any other
        self.storage.set_trial_user_attr(trial_id, "feasible", False)
        self.storage.set_trial_system_attr(trial_id, CONSTRAINT, 1.0)
        self.storage.set_trial_state_values(trial_id, TrialState.COMPLETE, [value])

    def _create(self, attrs: dict, xi) -> int:
        """One trial, RUNNING, written in one transaction with its tags (and params when known)."""
        params = {} if xi is None else {n: float(v) for n, v in zip(self.names, xi)}
        template = FrozenTrial(number=-1, state=TrialState.RUNNING, value=None, datetime_start=datetime.now(), datetime_complete=None,
                               params=params, distributions={n: self.dists[n] for n in params}, user_attrs=attrs, system_attrs={},
                               intermediate_values={}, trial_id=-1)
        return self.storage.create_new_trial(self.study._study_id, template_trial=template)

    def _suggest(self, trial_id: int, sampler) -> list[float]:
        """The point `sampler` proposes on trial `trial_id`: where its `sample_relative` (a model's joint proposal)
        gave a value outside [0, 1], that value (optuna silently draws an independent one instead)."""
        self.study.sampler = sampler
        trial = optuna.Trial(self.study, trial_id)
        xi = []
        for j, n in enumerate(self.names):
            xi.append(float(trial.suggest_float(n, 0.0, 1.0)))
            if j == len(self.names) // 2:
                pause_point("ask")
        relative = trial.relative_params
        return [float(relative[n]) if n in relative and not 0.0 <= float(relative[n]) <= 1.0 else x for n, x in zip(self.names, xi)]

    def _give_up(self, i: int, job: _Job) -> None:
        """A design interrupted MAX_INTERRUPTIONS times: one FAIL that counts, with the reason. A slot drawn by rejection
        (Sobol, random) whose design was never stored is drawn now (milliseconds, nothing trained), so that its
        rejected draws are told and counted like any slot's, and the FAIL holds the slot's own point."""
        stage, s = job.stage, job.slot
        design = s.design
        if design is None and self._drawn_in_slot(stage, s.slot):
            design = self._sobol_design(i, stage, s) if STAGE_KINDS.get(stage.kind).sobol_slot(stage, s.slot) else \
                self._random_design(i, stage, s)
        xi = design["xi"] if design else list(np.full(self.dim, 0.5))
        attrs = {"stage": stage.name, "slot": s.slot, "claim": s.claims, "owner": self.owner.token,
                 "sampler": (design or {}).get("sampler", "none")}
        attrs.update({k: v for k, v in (design or {}).items() if k in ("sobol_index", "rejected_before")})
        job.trial_id = self._create(attrs, xi)
        if design is not None and s.design is None:
            self.ledger.set_trial(s, job.trial_id, design)  # the slot holds the design drawn now, and points at the FAIL
        else:
            self.ledger.set_trial_id(s, job.trial_id)  # the slot points at the FAIL that counts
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
            if isinstance(points, dict):  # feasible_only: the candidates drawn again, in the same order
                for _ in range(points["redrawn"]):
                    es.ask(1)
                points = points["points"]
            have = [counted[j * pop + m] for m in range(pop)]
            worst = min((t.value for t in have if t.value is not None), default=0.0)
            es.tell([np.array(p) for p in points], [-(t.value if t.value is not None else worst) for t in have])
        X = es.ask()
        pause_point("generation")
        if not self.feasible_only:
            points = self.ledger.once(f"cmaes_gen:{stage.name}:{g}", lambda: [np.clip(x, 0.0, 1.0).tolist() for x in X])
            return {"xi": points[k], "sampler": "cma", "generation": g, "index": k}
        gen = self.ledger.once(f"cmaes_gen:{stage.name}:{g}", lambda: self._cma_feasible(stage, es, X))
        return {"xi": gen["points"][k], "sampler": "cma", "generation": g, "index": k, "rejected_before": gen["rejected"][k]}

    def _cma_feasible(self, stage: StageConfig, es, X) -> dict:
        """The generation with each candidate that cannot hover drawn again from the same distribution
        (es.ask(1), as pycma's ask_and_eval resamples): deterministic, and replayed by its count."""
        points, rejected, redrawn = [], [], 0
        for x in X:
            n = 0
            while not self._passes(np.clip(x, 0.0, 1.0)):
                n += 1
                if n >= self.cfg.max_rejections:
                    raise self._too_many_rejections(stage)
                x = es.ask(1)[0]
            redrawn += n
            points.append(np.clip(x, 0.0, 1.0).tolist())
            rejected.append(n)
        return {"points": points, "rejected": rejected, "redrawn": redrawn}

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
        xs, names = [job.xi for job in jobs], [f"trial-{job.number:04d}" for job in jobs]
        pruner = self.pruners.get(jobs[0].stage.name)
        kw = {} if pruner is None else {"rungs": [self._rung_reporter(job, pruner) for job in jobs]}
        if self._tells_saves:  # a kept checkpoint is progress: a preempted slot that advances is never given up
            kw["on_saved"] = lambda stages_done: [self.ledger.made_progress(job.slot, stages_done) for job in jobs]
        try:
            outcomes = self.objective.evaluate(xs, names=names, **kw)
        except Exception as e:
            if not machine_refused_write(e):
                raise
            try:  # a write the machine refused (objective.guarded): the batch is given back uncounted, then the study stops
                self._give_back(jobs, "a file could not be written")
            except Exception as e2:  # noqa: BLE001 - the storage refuses writes too: a resume takes the slots over
                log.warning("could not give the batch's slots back (%s); the next run takes them over", type(e2).__name__)
            raise
        for job, o in zip(jobs, outcomes):
            self._finish(job, o)

    def _rung_reporter(self, job: _Job, pruner):
        """report(step, value) -> True when the pruner stops the design: the value is the trial's
        intermediate value at `step` (epochs each run trained) before the pruner reads the study."""
        def report(step: int, value: float) -> bool:
            pause_point("rung")
            try:
                self.storage.set_trial_intermediate_value(job.trial_id, int(step), float(value))
            except optuna.exceptions.UpdateFinishedTrialError:
                return True  # taken over meanwhile (this worker was given up for dead): its result is not kept
            return bool(pruner.prune(rung_study(self.study, pruner), self.storage.get_trial(job.trial_id)))

        return report

    def _best_with(self, o: Outcome) -> float | None:
        prior = self.best_value()
        value = o.value if o.feasible and not o.pruned else None  # an infeasible design's 0, a pruned one's rung value: no result
        return value if prior is None else (prior if value is None else max(prior, value))

    def _finish(self, job: _Job, o: Outcome) -> None:
        if o.interrupted:  # cut off before it was judged: the same design again, by whichever worker comes
            log.warning("%s: interrupted before it was judged (%s); the design will be evaluated again", _named(job), o.error)
            if self.tracker and job.run:
                self.tracker.abandon_evaluation(job.run)
            self._interrupt(job.trial_id)
            self.ledger.release(job.slot)
            return
        if self.feasible_only and job.slot.design is not None:  # the draws this design cost, for MLflow and the summary
            o.metrics["rejected_before"] = int(job.slot.design.get("rejected_before", 0))
        # the curves stay out of the ledger row (MLflow has them; a recovered outcome is logged without them)
        durable = {**o.to_dict(), "trial_id": job.trial_id, "number": job.number, "run": job.run, "software": self.software_id}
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
        self._tell(job, o, self.software_id)

    def _tell(self, job: _Job, o: Outcome, software: str | None) -> None:
        try:
            epochs = {"run_epochs": int(o.metrics["run_epochs"])} if "run_epochs" in o.metrics else {}
            sw = {"software": software} if software else {}
            for k, v in {"feasible": o.feasible, **epochs, **sw, **({"error": o.error[:2000]} if o.error else {})}.items():
                self.storage.set_trial_user_attr(job.trial_id, k, v)
            if self.feasible_only:
                self.storage.set_trial_system_attr(job.trial_id, CONSTRAINT, 0.0 if o.feasible else 1.0)
            pause_point("tell")
            if o.value is None:
                self.storage.set_trial_state_values(job.trial_id, TrialState.FAIL)
            elif o.pruned:  # stopped at a boundary: PRUNED with the intermediate value the pruner saw
                self.storage.set_trial_state_values(job.trial_id, TrialState.PRUNED, [o.value])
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
