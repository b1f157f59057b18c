"""Optimizer settings (conf/optimizer/): a list of stages run in order on one persistent study."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List

from hexdesign.errors import ConfigError

KINDS = ("sobol", "random", "tpe", "gp", "cmaes")


@dataclass
class StageConfig:
    """One optimizer stage. `kind` picks the algorithm; the stage's trials carry `name`."""

    name: str = "bo"
    kind: str = "gp"  # sobol | random | tpe | gp (optuna) | cmaes (the cma package)
    budget: int = 750  # evaluations in this stage at most
    patience: int = 0  # stop after this many evaluations without a new best (0: never)
    n_startup: int = 0  # gp/tpe: the first n points of the stage come from a scrambled Sobol sequence
    sigma0: float = 0.25  # cmaes: initial step size in xi-space
    popsize: int = 0  # cmaes: population per generation (0: cma's default 4 + 3 ln d)
    seed: int = 0


@dataclass
class OptimizerConfig:
    stages: List[StageConfig] = field(default_factory=list)
    batch_size: int = 1  # q designs asked and evaluated together
    study_name: str = "hexdesign"
    storage: str = "sqlite:///outputs/optuna.db"  # a database URL (SQLite, PostgreSQL): the budget ledger lives there

    def validate(self, prefix: str = "optimizer") -> None:
        if not self.stages:
            raise ConfigError(f"{prefix}.stages", "needs at least one stage")
        names = [s.name for s in self.stages]
        if len(set(names)) != len(names):
            raise ConfigError(f"{prefix}.stages", f"stage names must be unique, got {names}")
        for i, s in enumerate(self.stages):
            if s.kind not in KINDS:
                raise ConfigError(f"{prefix}.stages[{i}].kind", f"must be one of {list(KINDS)}, got '{s.kind}'")
            if s.budget < 0 or s.patience < 0 or s.n_startup < 0:
                raise ConfigError(f"{prefix}.stages[{i}].budget", "budget, patience and n_startup must be >= 0")
            if s.kind == "cmaes" and not 0 < s.sigma0 <= 1:
                raise ConfigError(f"{prefix}.stages[{i}].sigma0", f"must be in (0, 1], got {s.sigma0}")
        if self.batch_size < 1:
            raise ConfigError(f"{prefix}.batch_size", f"must be >= 1, got {self.batch_size}")
