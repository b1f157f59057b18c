"""Objectives: what a study maximises. Each evaluates a batch of design vectors in one call."""

from __future__ import annotations

import math
import traceback
from dataclasses import dataclass, field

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


def guarded(fn, xi) -> Outcome:
    """Run one evaluation; an exception or a non-finite value becomes a failed Outcome."""
    try:
        out = fn(xi)
    except Exception as e:  # noqa: BLE001 - any failure of one design must not stop the study
        return Outcome(None, error=f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}")
    if out.value is not None and not math.isfinite(out.value):
        return Outcome(None, out.feasible, out.metrics, out.params, out.artifacts, error=f"non-finite value {out.value}")
    return out


@dataclass
class AnalyticObjective:
    """A cheap stand-in for tests of the optimizer logic alone.

    value = 10 - 10 * ||xi - optimum||^2 / dim; designs with xi[0] < infeasible_below are
    'infeasible' (value 0, never 'trained'); xi[0] > nan_above returns NaN (a broken evaluation)."""

    dim: int = 15
    optimum: float = 0.7
    infeasible_below: float = 0.05
    nan_above: float = 2.0  # > 1: never
    raise_above: float = 2.0  # > 1: never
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
        return [guarded(self._one, x) for x in xs]
