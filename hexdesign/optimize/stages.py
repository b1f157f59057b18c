"""Optimizer stage kinds: what `optimizer.stages[i].kind` names, one registry entry per algorithm.

A stage kind says which of its slots take a point of the stage's scrambled Sobol sequence (deterministic
per slot, so every worker draws the same) and which optuna sampler suggests the others. `cmaes` is the
study's own generation-by-generation CMA-ES (hexdesign/optimize/study.py); a plugin adds a sampler-based
kind by registering a StageKind under a new name (README, "Extending").
"""

from __future__ import annotations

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

        return optuna.samplers.GPSampler(seed=seed, n_startup_trials=0)


class CMAESStage(StageKind):
    """CMA-ES in generations stored with the study, started at the best of the stages before it (study.py)."""


STAGE_KINDS.register("sobol", SobolStage())
STAGE_KINDS.register("random", RandomStage())
STAGE_KINDS.register("tpe", TPEStage())
STAGE_KINDS.register("gp", GPStage())
STAGE_KINDS.register("cmaes", CMAESStage())
