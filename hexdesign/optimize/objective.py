"""Objectives: what a study maximises. Each evaluates a batch of design vectors in one call."""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass, field, fields

import numpy as np


@dataclass
class Outcome:
    """The result of one evaluation. value None means the evaluation failed (error says why)."""

    value: float | None
    feasible: bool = True
    metrics: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    artifacts: dict = field(default_factory=dict)  # name -> file path, for the tracker
    curves: dict = field(default_factory=dict)  # seed -> per-epoch points (the evaluation's training curves), for the tracker
    error: str | None = None
    # True when the evaluation was cut off before it could be judged (a cancelled launcher job, a
    # preempted worker): the study retries the design instead of recording a FAIL.
    interrupted: bool = False
    # True when an optuna pruner stopped the design at a halving boundary (multi-fidelity across designs):
    # value is the intermediate task performance the pruner saw, and the trial ends PRUNED with it
    pruned: bool = False

    def to_dict(self) -> dict:
        """The outcome as JSON-ready data: outcome.json, a launcher job's return value, the ledger's durable
        row. The curves stay out (MLflow holds them); artifacts become path strings."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "curves"}
        d["artifacts"] = {k: str(v) for k, v in self.artifacts.items()}
        return d

    @classmethod
    def from_evaluation(cls, res, metrics: dict | None = None, params: dict | None = None, artifacts: dict | None = None) -> Outcome:
        """The study's outcome of an airframe's EvaluationResult: its task performance, feasibility, metrics and
        curves, with what the objective adds (the airframe's own metrics, parameters and files)."""
        kept = res.kept_seed
        return cls(res.task_performance, res.hover_feasible, {**res.metrics(), **(metrics or {})},
                   {**(params or {}), **({"kept_seed": kept} if kept is not None else {})}, artifacts or {}, curves=res.curves,
                   pruned=res.pruned)

    @classmethod
    def from_dict(cls, d: dict) -> Outcome:
        """Back from `to_dict` (keys it does not know, such as the ledger's trial id, are left aside)."""
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})


def guarded(fn, xi) -> Outcome:
    """Run one evaluation; an exception or a non-finite value becomes a failed Outcome. A write the machine refused
    (files.machine_refused_write: a full disk, a file size limit, a read-only mount; a checkpoint or result file) is
    the machine's, not the design's: it stops the study (its slot is given back, and the same command retries the
    design from its last checkpoint) instead of spending the budget on failures that say nothing of the designs."""
    from hexdesign.files import machine_refused_write

    try:
        out = fn(xi)
    except Exception as e:  # noqa: BLE001 - any failure of one design must not stop the study
        if machine_refused_write(e):
            raise
        return Outcome(None, error=f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}")
    if out.value is not None and not math.isfinite(out.value):
        return Outcome(None, out.feasible, out.metrics, out.params, out.artifacts, error=f"non-finite value {out.value}")
    return out


@dataclass
class AnalyticObjective:
    """A cheap stand-in for tests of the optimizer logic alone.

    value = 10 - 10 * ||xi - optimum||^2 / dim; designs with xi[0] < infeasible_below are
    'infeasible' (value 0, never 'trained'); xi[0] > nan_above returns NaN (a broken evaluation);
    each evaluation takes delay_s seconds (the fault tests' stand-in for a training)."""

    dim: int = 15
    optimum: float = 0.7
    infeasible_below: float = 0.05
    nan_above: float = 2.0  # > 1: never
    raise_above: float = 2.0  # > 1: never
    delay_s: float = 0.0
    trained: int = 0  # how many feasible designs were 'trained'

    def _one(self, xi) -> Outcome:
        x = np.asarray(xi, float)
        if x[0] < self.infeasible_below:
            return Outcome(0.0, feasible=False)
        if x[0] > self.raise_above:
            raise RuntimeError("simulated crash of the evaluation")
        self.trained += 1
        if x[0] > self.nan_above:
            return Outcome(float("nan"))
        return Outcome(float(10.0 - 10.0 * np.sum((x - self.optimum) ** 2) / self.dim), metrics={"distance": float(np.linalg.norm(x - self.optimum))})

    def feasible_design(self, xi) -> bool:
        """The hover check's stand-in (optimizer.feasible_only proposes only designs passing it)."""
        return bool(np.asarray(xi, float)[0] >= self.infeasible_below)

    def evaluate(self, xs: list, names: list[str] | None = None) -> list[Outcome]:
        time.sleep(self.delay_s * len(xs))
        return [guarded(self._one, x) for x in xs]


@dataclass
class FidelityAnalytic(AnalyticObjective):
    """The analytic objective measured the way a design is trained: `seeds` runs of `epochs[i]` more epochs
    per halving stage (run-epochs = GPU-epochs), and at e of the E epochs in all a value that is biased
    and noisier the earlier it is read, converging to the true one:

        value(x, e) = true(x) - bias * (1 - e/E) * (1 + sin(2 pi w.x)) + noise * (0.25 + 0.75 (1 - e/E)) * eps

    (w fixed by noise_seed; eps a standard normal draw fixed by x, e and noise_seed: a value is a
    function of the design and the fidelity, so repeated and resumed studies read the same values).
    At each boundary but the last, rungs[j](epochs, value) -> True stops design j (an optuna pruner)."""

    epochs: tuple = (100, 100, 200)
    seeds: int = 2
    noise: float = 0.5
    bias: float = 2.0
    noise_seed: int = 0

    def true_value(self, x) -> float:
        return float(10.0 - 10.0 * np.sum((np.asarray(x, float) - self.optimum) ** 2) / self.dim)

    def value_at(self, x, e: int) -> float:
        x = np.asarray(x, float)
        late = 1.0 - e / sum(self.epochs)
        w = np.random.default_rng([self.noise_seed, 7]).normal(size=self.dim)
        bits = [int(v) for v in np.round(x * 2**40)]
        eps = np.random.default_rng([self.noise_seed, int(e), *bits]).normal()
        return float(self.true_value(x) - self.bias * late * (1.0 + np.sin(2 * np.pi * w @ x)) + self.noise * (0.25 + 0.75 * late) * eps)

    def rung_steps(self) -> list[int]:
        """Epochs each run has trained at the halving boundaries (where rungs are reported)."""
        return [int(v) for v in np.cumsum(self.epochs)[:-1]]

    def final_step(self) -> int:
        return int(sum(self.epochs))

    def evaluate(self, xs: list, names: list[str] | None = None, rungs: list | None = None) -> list[Outcome]:
        out: list[Outcome | None] = [None] * len(xs)
        alive = []
        for j, x in enumerate(xs):
            x0 = float(np.asarray(x, float)[0])
            if x0 < self.infeasible_below:
                out[j] = Outcome(0.0, feasible=False, metrics={"run_epochs": 0})
            elif x0 > min(self.raise_above, self.nan_above):  # a broken evaluation, as AnalyticObjective's
                out[j] = guarded(self._one, x)
            else:
                alive.append(j)
                self.trained += 1
        legs = len(self.epochs)
        for step in self.rung_steps():  # every design of the batch at one boundary, in batch order
            time.sleep(self.delay_s * len(alive) / legs)  # training up to the boundary (delay_s per design in all)
            for j in list(alive):
                v = self.value_at(xs[j], step)
                if rungs is not None and rungs[j](step, v):
                    out[j] = Outcome(v, pruned=True, metrics={"run_epochs": self.seeds * step, "true_value": self.true_value(xs[j])})
                    alive.remove(j)
        time.sleep(self.delay_s * len(alive) / legs)
        for j in alive:
            out[j] = Outcome(self.value_at(xs[j], self.final_step()),
                             metrics={"run_epochs": self.seeds * self.final_step(), "true_value": self.true_value(xs[j])})
        return out
