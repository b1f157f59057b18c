"""Optimizer settings (hexdesign/conf/optimizer/): a list of stages run in order on one persistent study."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List

from hexdesign.errors import ConfigError
from hexdesign.optimize.stages import STAGE_KINDS
from hexdesign.optimize.storage import check_storage_url
from hexdesign.validation import at_least, at_most, folder_name, in_range, one_of

SOFTWARE_CHANGE = ("warn", "refuse")  # optimizer.on_software_change
PRUNERS = ("none", "successive_halving", "hyperband")  # optuna's pruners a stage may use across designs


@dataclass
class StageConfig:
    """One optimizer stage. `kind` picks the algorithm; the stage's trials carry `name`."""

    name: str = "bo"
    kind: str = "gp"  # a name in hexdesign.optimize.stages.STAGE_KINDS: sobol | random | tpe | gp (optuna) | cmaes (the cma package),
    # or a plugin's (`hexdesign-optimize --help` lists them all)
    budget: int = 750  # evaluations in this stage at most
    patience: int = 0  # stop after this many evaluations without a new best (0: never)
    n_startup: int = 0  # gp/tpe: the first n points of the stage come from a scrambled Sobol sequence
    sigma0: float = 0.25  # cmaes: initial step size in xi-space
    popsize: int = 0  # cmaes: population per generation (0: cma's default 4 + 3 ln d)
    seed: int = 0
    # multi-fidelity across designs: at each halving boundary of the evaluation an optuna pruner stops the
    # weakest designs of the batch (none | successive_halving | hyperband); reduction_factor is its eta
    pruner: str = "none"
    reduction_factor: int = 2
    budget_epochs: int = 0  # no design starts once the stage's finished ones trained this many run-epochs (0: no limit)
    # gp: fit the GP on the designs a pruner stopped too, at the last value it saw (optuna's GP alone ignores
    # pruned trials and proposes the pruned region again; TPE ranks them below the completed in any case)
    pruned_in_model: bool = True

    def validate(self, prefix: str = "optimizer.stages[0]") -> None:
        if not str(self.name).strip() or "/" in str(self.name):
            raise ConfigError(f"{prefix}.name", f"must be a non-empty name without '/' (its trials carry it), got {self.name!r}")
        STAGE_KINDS.check(f"{prefix}.kind", self.kind)
        for name in ("budget", "patience", "n_startup", "popsize", "seed", "budget_epochs"):
            at_least(f"{prefix}.{name}", getattr(self, name), 0)
        at_most(f"{prefix}.budget", self.budget, 100_000, "evaluations in one stage; the paper's task B study made 838")
        if self.pruner not in PRUNERS:
            raise ConfigError(f"{prefix}.pruner", f"must be one of {list(PRUNERS)}, got '{self.pruner}'")
        at_least(f"{prefix}.reduction_factor", self.reduction_factor, 2)
        # checked whatever the kind: a field only cmaes reads is still a typo on a gp stage (and a stage's kind may be
        # changed on the command line while its other fields stay)
        in_range(f"{prefix}.sigma0", self.sigma0, 0.0, 1.0, low_open=True)
        if self.popsize == 1:
            raise ConfigError(f"{prefix}.popsize", "must be 0 (cma's default) or at least 2, got 1")
        at_most(f"{prefix}.popsize", self.popsize, 100_000, "designs in one CMA-ES generation, asked and stored at once")


@dataclass
class OptimizerConfig:
    stages: List[StageConfig] = field(default_factory=list)
    batch_size: int = 1  # q designs asked and evaluated together
    study_name: str = "hexdesign"
    storage: str = "sqlite:///outputs/optuna.db"  # a database URL (SQLite, PostgreSQL): the budget ledger lives there
    # every stage proposes only designs that pass the hover check after repair (rejected draws cost no budget)
    feasible_only: bool = True
    max_rejections: int = 1000  # feasible_only: draws per design before the study stops with an error
    # a study resumed under other package versions (torch, optuna, ...: hexdesign/provenance.py), whose trainings may
    # then score differently in the last bits: warn (name the packages, go on) or refuse (stop before anything runs)
    on_software_change: str = "warn"

    def validate(self, prefix: str = "optimizer") -> None:
        if not self.stages:
            raise ConfigError(f"{prefix}.stages", "needs at least one stage")
        names = [s.name for s in self.stages]
        if len(set(names)) != len(names):
            raise ConfigError(f"{prefix}.stages", f"stage names must be unique, got {names}")
        for i, s in enumerate(self.stages):
            s.validate(f"{prefix}.stages[{i}]")
        if all(s.budget == 0 for s in self.stages):
            raise ConfigError(f"{prefix}.stages", f"every stage has budget 0 ({', '.join(names)}): the study would evaluate nothing")
        at_least(f"{prefix}.batch_size", self.batch_size, 1)
        at_most(f"{prefix}.batch_size", self.batch_size, 1024, "designs trained together in one simulation")
        at_least(f"{prefix}.max_rejections", self.max_rejections, 1)
        one_of(f"{prefix}.on_software_change", self.on_software_change, SOFTWARE_CHANGE)
        # a SQLite storage's studies keep their checkpoints in <storage>-checkpoints/<study_name>/
        folder_name(f"{prefix}.study_name", self.study_name, "its checkpoints go to a folder of that name")
        check_storage_url(self.storage, f"{prefix}.storage")
