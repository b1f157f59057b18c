"""Optimizer stage kinds: what `optimizer.stages[i].kind` names, one registry entry per algorithm.

A stage kind says which of its slots take a point of the stage's scrambled Sobol sequence (deterministic
per slot, so every worker draws the same) and which optuna sampler suggests the others. `cmaes` is the
study's own generation-by-generation CMA-ES (hexdesign/optimize/study.py); a plugin adds a sampler-based
kind by registering a StageKind under a new name (README, "Extending").
"""

from __future__ import annotations

import copy
import functools

from hexdesign.registry import Registry

STAGE_KINDS: Registry = Registry("optimizer stage kind")


class StageKind:
    """A stage whose designs an optuna sampler suggests."""

    def sobol_slot(self, stage, slot: int) -> bool:
        """True: slot `slot` of the stage takes point `slot` of the stage's Sobol sequence instead."""
        return False

    def sampler(self, stage, seed: int):
        """The optuna sampler for one suggestion (stage: a StageConfig; seed: the slot's own)."""
        raise NotImplementedError(f"{type(self).__name__} suggests no designs through optuna")


def sobol_sampler(stage):
    import optuna

    return optuna.samplers.QMCSampler(qmc_type="sobol", scramble=True, seed=stage.seed)


class SobolStage(StageKind):
    def sobol_slot(self, stage, slot: int) -> bool:
        return True

    def sampler(self, stage, seed: int):
        return sobol_sampler(stage)


class RandomStage(StageKind):
    def sampler(self, stage, seed: int):
        import optuna

        return optuna.samplers.RandomSampler(seed=seed)


class SobolStartedStage(StageKind):
    """The first `n_startup` slots of the stage are Sobol points; the model-based sampler suggests the rest."""

    def sobol_slot(self, stage, slot: int) -> bool:
        return slot < stage.n_startup


class TPEStage(SobolStartedStage):
    def sampler(self, stage, seed: int):
        import optuna

        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=0)


class GPStage(SobolStartedStage):
    def sampler(self, stage, seed: int):
        import optuna

        if stage.pruned_in_model:
            return pruned_aware_gp(seed)
        return optuna.samplers.GPSampler(seed=seed, n_startup_trials=0)


def last_reported_value(trial) -> float | None:
    """A trial's value, or for a pruned one without it the last intermediate value (what its pruner saw)."""
    if trial.value is not None:
        return trial.value
    return trial.intermediate_values[max(trial.intermediate_values)] if trial.intermediate_values else None


class _PrunedReadAsComplete:
    """A study as optuna's GP reads it, but each PRUNED trial with a reported value reads as COMPLETE at that
    value. optuna's GPSampler fits only COMPLETE trials: with a pruner across designs it would never learn
    that a region was pruned and propose it again (measured: BENCHMARKS.md, design search gain). A pruned
    value is a lower-fidelity one, and for a training curve a pessimistic one: the GP sees the design as no
    better than the pruner found it. Everything else is the study itself."""

    def __init__(self, study):
        self._study = study

    def __getattr__(self, name):
        return getattr(self._study, name)

    def _get_trials(self, deepcopy: bool = False, states=None, use_cache: bool = False):
        from optuna.trial import TrialState

        if states is None or TrialState.COMPLETE not in states:
            return self._study._get_trials(deepcopy=deepcopy, states=states, use_cache=use_cache)
        out = []
        for t in self._study._get_trials(deepcopy=deepcopy, states=(*states, TrialState.PRUNED), use_cache=use_cache):
            if t.state == TrialState.PRUNED:
                value = last_reported_value(t)
                if value is None:
                    continue
                t = copy.copy(t)  # the storage's own trial stays as it is
                t.state, t.values = TrialState.COMPLETE, [value]
            out.append(t)
        return out


@functools.cache
def _pruned_aware_gp_class():
    import optuna  # imported when a GP stage first suggests, not with the config schemas

    class PrunedAwareGPSampler(optuna.samplers.GPSampler):
        """optuna's GPSampler fitted on the completed trials and the pruned ones at their last reported value."""

        def sample_relative(self, study, trial, search_space):
            return super().sample_relative(_PrunedReadAsComplete(study), trial, search_space)

    return PrunedAwareGPSampler


def pruned_aware_gp(seed: int):
    return _pruned_aware_gp_class()(seed=seed, n_startup_trials=0)


class CMAESStage(StageKind):
    """CMA-ES in generations stored with the study, started at the best of the stages before it (study.py)."""


STAGE_KINDS.register("sobol", SobolStage())
STAGE_KINDS.register("random", RandomStage())
STAGE_KINDS.register("tpe", TPEStage())
STAGE_KINDS.register("gp", GPStage())
STAGE_KINDS.register("cmaes", CMAESStage())
