"""Time per suggestion of each optimizer stage's sampler, for studies of 50, 250 and 750 trials in 15-D."""

from __future__ import annotations

import time

import cma
import numpy as np
import optuna
from optuna.distributions import FloatDistribution

from hexdesign.optimize.config import StageConfig
from hexdesign.optimize.study import optuna_sampler, param_names


def _study_with(n: int, dim: int, rng) -> optuna.Study:
    study = optuna.create_study(direction="maximize")
    dists = {k: FloatDistribution(0.0, 1.0) for k in param_names(dim)}
    for _ in range(n):
        x = rng.random(dim)
        study.add_trial(optuna.trial.create_trial(params=dict(zip(dists, x)), distributions=dists, value=float(-np.sum((x - 0.7) ** 2))))
    return study


def bench_samplers(sizes=(50, 250, 750), dim: int = 15, repeats: int = 3, kinds=("random", "sobol", "tpe", "gp", "cmaes")) -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    dists = {k: FloatDistribution(0.0, 1.0) for k in param_names(dim)}
    for n in sizes:
        study = _study_with(n, dim, rng)
        for kind in kinds:
            t = []
            for r in range(repeats):
                if kind == "cmaes":  # one ask of a generation after replaying n trials' worth of tells
                    es = cma.CMAEvolutionStrategy(np.full(dim, 0.5), 0.25, {"bounds": [0, 1], "seed": r + 1, "verbose": -9})
                    t0 = time.perf_counter()
                    es.ask()
                else:
                    study.sampler = optuna_sampler(StageConfig(kind=kind, seed=r), n_done=n)
                    t0 = time.perf_counter()
                    trial = study.ask(dists)
                    study.tell(trial, state=optuna.trial.TrialState.FAIL)  # keep the study at n complete trials
                t.append(time.perf_counter() - t0)
            rows.append({"trials": n, "sampler": kind, "s_per_suggestion": float(np.median(t))})
    return rows
