"""What `objective.kind` builds: the study's objective from the optimize config, one registry entry per kind."""

from __future__ import annotations

from pathlib import Path

from hexdesign.optimize.objective import AnalyticObjective, FidelityAnalytic
from hexdesign.registry import Registry

# kind -> builder(cfg: OptimizeConfig, out: the run directory) -> an objective (`evaluate(xs, names)`)
OBJECTIVES: Registry = Registry("objective kind")

# the kinds that build and train nothing (a formula of xi scores each design), as hexdesign-report describes them: its
# page names no task, evaluation protocol or PPO preset for them, and no airframe as the best design. A plugin's
# stand-in adds its kind here; any other kind is taken to train its designs as `airframe` does.
STAND_INS = {
    "analytic": "a stand-in formula of the design's xi, for tests of the optimizer: no airframe is built, nothing is trained",
    "fidelity": "the analytic stand-in read at halving boundaries, for tests of multi-fidelity: no airframe is built, "
                "nothing is trained",
}


@OBJECTIVES.register("airframe")
def airframe_objective(cfg, out: Path):
    """Train and measure each design; its files go to out/evaluations/trial-<number>."""
    from hexdesign.evaluation.halving import AirframeEvaluator
    from hexdesign.optimize.airframe_objective import AirframeObjective

    ev = AirframeEvaluator(cfg.task, cfg.motor, cfg.sim, cfg.ppo, cfg.evaluation)
    return AirframeObjective(cfg.design, cfg.airframe, ev, Path(out) / "evaluations", cfg.repair_seed,
                             checkpoint_dir=checkpoint_dir(cfg.optimizer, Path(out)))


def checkpoint_dir(opt, out: Path) -> Path:
    """Where the study's evaluations keep their halving checkpoints: beside a SQLite storage, which every run
    of the study shares (the next run of the same command finds them); else in this run's folder."""
    from sqlalchemy.engine import make_url

    url = make_url(opt.storage)
    if url.get_backend_name() == "sqlite" and url.database not in (None, "", ":memory:"):
        db = Path(url.database)
        return db.parent / f"{db.stem}-checkpoints" / opt.study_name
    return Path(out) / "evaluations" / "checkpoints"


def _analytic_fields(cfg) -> dict:
    o = cfg.objective
    return dict(dim=cfg.design.dim, optimum=o.optimum, infeasible_below=o.infeasible_below, nan_above=o.nan_above,
                raise_above=o.raise_above, delay_s=o.delay_s)


@OBJECTIVES.register("analytic")
def analytic_objective(cfg, out: Path) -> AnalyticObjective:
    return AnalyticObjective(**_analytic_fields(cfg))


@OBJECTIVES.register("fidelity")
def fidelity_objective(cfg, out: Path) -> FidelityAnalytic:
    """The analytic objective read at halving boundaries, for multi-fidelity studies without a GPU (chaos, gain)."""
    o = cfg.objective
    return FidelityAnalytic(**_analytic_fields(cfg), epochs=tuple(int(e) for e in o.epochs), seeds=o.seeds, noise=o.noise, bias=o.bias,
                            noise_seed=o.noise_seed)


def make_objective(cfg, out: Path):
    return OBJECTIVES.get(cfg.objective.kind, "objective.kind")(cfg, out)
