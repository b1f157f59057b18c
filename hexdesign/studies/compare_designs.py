"""The airframes a comparison flies: the optimized design (a fixed xi or a study's best feasible trial)
and the baselines, scaled to its mean arm length."""

from __future__ import annotations

import numpy as np

from hexdesign.design.build import build_airframe
from hexdesign.errors import ConfigError
from hexdesign.options import load_option
from hexdesign.studies.compare_config import CompareConfig, OptimizedDesign


def optimized_xi(o: OptimizedDesign) -> tuple[list, str]:
    """The design vector and where it comes from, in words for the tables and the report."""
    if o.xi is not None:
        return list(o.xi), "a fixed xi given in the configuration (compare.optimized.xi), not a study's result"
    if o.study is None or o.storage is None:
        raise ConfigError("compare.optimized", "give xi, or study and storage of an optimization study")
    import optuna
    from optuna.trial import TrialState

    from hexdesign.optimize.storage import check_storage

    check_storage(o.storage, "compare.optimized.storage", must_exist=True)  # missing, damaged or silent: one line, nothing written
    try:
        trials = optuna.load_study(study_name=o.study, storage=o.storage).get_trials(states=(TrialState.COMPLETE,))
    except KeyError as e:
        raise ConfigError("compare.optimized.study", f"no study '{o.study}' at {o.storage} ({e})") from None
    feasible = [t for t in trials if t.user_attrs.get("feasible", True)]  # an infeasible 0 is never the result
    if not feasible:
        raise ConfigError("compare.optimized.study", f"study '{o.study}' at {o.storage} has no finished feasible trial")
    best = max(feasible, key=lambda t: (t.value, -t.number))
    return [best.params[k] for k in sorted(best.params)], f"the best feasible trial ({best.number}, {best.value:.2f}) of study '{o.study}'"


def build_designs(cfg: CompareConfig) -> tuple[dict, float]:
    """{name: BuiltAirframe} with the optimized design first, and the mean arm length the baselines were matched to."""
    from hexdesign.design.mass import arm_lengths

    enc = load_option("design", cfg.optimized.encoding)
    enc.xi, _ = optimized_xi(cfg.optimized)
    opt = build_airframe(enc, cfg.airframe)
    designs = {cfg.optimized.name: opt}
    target = float(np.mean(arm_lengths(opt.airframe.layout, cfg.airframe.cage_size_m)))
    for name in cfg.baselines:
        b = load_option("design", name)
        if cfg.match_arm_length:
            b.arm_length_m = target
        designs[name] = build_airframe(b, cfg.airframe)
    return designs, target
