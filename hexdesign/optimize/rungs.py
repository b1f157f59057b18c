"""Multi-fidelity across designs: at each halving boundary of an evaluation, each design's intermediate
task performance is reported to its trial (`trial.report`, step = epochs each run has trained) and an
optuna pruner (successive halving, i.e. ASHA, or Hyperband) decides whether the design goes on.

The pruner sees the study without the trials that hold no evaluation of their own: feasible_only's
rejected draws and the FAIL trials of interrupted or duplicate draws (an interrupted design is
evaluated again under a new trial; its first trial's rung values would otherwise count twice). The new
trial gets them again: an evaluation resumed from its checkpoint reports the boundaries it had passed
(`halving.replay_boundaries`, the decisions taken standing), and Hyperband draws a trial's bracket from its
stage and slot (`SlotHyperbandPruner`), not from its trial number, which a kill shifts. So a resumed study,
whose rung values are all in the storage, takes the decisions an uninterrupted one takes.
"""

from __future__ import annotations

import binascii
import copy

import optuna
from optuna.trial import TrialState

from hexdesign.errors import ConfigError
from hexdesign.optimize.config import StageConfig


def check_rungs(stage: StageConfig, steps: list[int], final: int, prefix: str) -> bool:
    """False when the evaluation has no halving boundary (nothing to prune at: the stage evaluates
    whole designs); otherwise the boundaries must be the pruner's rungs, step r at steps[0] * eta**r
    (optuna's rung schedule)."""
    if not steps:
        return False
    want = [steps[0] * stage.reduction_factor ** r for r in range(len(steps))]
    if list(steps) != want:
        raise ConfigError(f"{prefix}.reduction_factor", f"the evaluation's halving boundaries at {list(steps)} epochs are not "
                                                        f"the pruner's rungs {want} (first boundary x {stage.reduction_factor}^r): "
                                                        "choose reduction_factor or evaluation.epochs to match")
    if final <= steps[-1]:
        raise ConfigError(f"{prefix}.pruner", f"the evaluation must train past its last boundary ({steps[-1]} epochs), got {final}")
    return True


class SlotHyperbandPruner(optuna.pruners.HyperbandPruner):
    """optuna's Hyperband with each trial's bracket drawn from its stage and budget slot, not its trial number: a
    retried design is a new trial, and every trial a kill leaves behind shifts the numbers of all later ones,
    which would move them to other brackets and change decisions an uninterrupted study takes."""

    def _get_bracket_id(self, study: optuna.Study, trial) -> int:
        if len(self._pruners) == 0:
            return 0
        slot = trial.user_attrs.get("slot")
        key = f"{study.study_name}_{trial.number}" if slot is None else f"{study.study_name}_{trial.user_attrs.get('stage')}_{slot}"
        n = binascii.crc32(key.encode()) % self._total_trial_allocation_budget
        for bracket_id, budget in enumerate(self._trial_allocation_budgets):
            n -= budget
            if n < 0:
                return bracket_id
        return len(self._trial_allocation_budgets) - 1


def make_pruner(stage: StageConfig, steps: list[int], final: int) -> optuna.pruners.BasePruner:
    if stage.pruner == "successive_halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource=steps[0], reduction_factor=stage.reduction_factor,
                                                      min_early_stopping_rate=0)
    return SlotHyperbandPruner(min_resource=steps[0], max_resource=final, reduction_factor=stage.reduction_factor)


def holds_rungs(t) -> bool:
    return not t.user_attrs.get("rejected") and not (t.state == TrialState.FAIL and "error" not in t.user_attrs)


def rung_study(study: optuna.Study, pruner: optuna.pruners.BasePruner) -> optuna.Study:
    """The study as its pruner must see it: only trials that hold an evaluation of their own."""
    view = copy.copy(study._storage)
    every = study._storage.get_all_trials

    def get_all_trials(study_id, deepcopy=True, states=None):
        return [t for t in every(study_id, deepcopy=deepcopy, states=states) if holds_rungs(t)]

    view.get_all_trials = get_all_trials
    return optuna.Study(study.study_name, storage=view, pruner=pruner)
