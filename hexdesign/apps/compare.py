"""hexdesign-compare: the optimized airframe against the baselines, repeated trainings, cross-task
evaluation, sensitivity to task variations, figures; tables to CSV/Markdown, everything to MLflow."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import List, Optional

import hydra
import numpy as np
from hydra import compose
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

from hexdesign.apps.common import CONFIG_PATH, load_config, run_dir, user_errors_exit, write_json
from hexdesign.apps.written import print_written
from hexdesign.config import PhysicsSetup
from hexdesign.design.build import build_airframe
from hexdesign.design.encoding import MirroredEncoding
from hexdesign.errors import ConfigError
from hexdesign.evaluation.config import EvaluationConfig
from hexdesign.evaluation.halving import AirframeEvaluator
from hexdesign.evaluation.performance import deterministic_policy, record_trajectory
from hexdesign.optimize.storage import check_storage_url
from hexdesign.rl.config import PPOConfig
from hexdesign.rl.networks import ActorCritic
from hexdesign.sim.config import RandomizationConfig
from hexdesign.studies.compare import (
    AIRFRAME_FIELDS,
    PCT_NOTE,
    RANDOMIZED_SUFFIX,
    SensitivityConfig,
    compare_table,
    for_display,
    smoothing_table,
    summary_table,
    train_all,
)
from hexdesign.studies.poses import pose_table
from hexdesign.threads import apply_cpu_threads
from hexdesign.tracking.config import TrackingConfig
from hexdesign.validation import at_least
from hexdesign.viz.airframe import plot_envelopes, render_airframe
from hexdesign.viz.compare import plot_bars, plot_sensitivity, plot_trajectories

log = logging.getLogger(__name__)


@dataclass
class OptimizedDesign:
    """The design to compare: a point of an encoding, or the best trial of a stored study."""

    encoding: str = "hex15"
    xi: Optional[List[float]] = None
    study: Optional[str] = None
    storage: Optional[str] = None
    name: str = "optimized"


@dataclass
class CompareConfig(PhysicsSetup):
    name: str = "compare"
    optimized: OptimizedDesign = field(default_factory=OptimizedDesign)
    baselines: List[str] = field(default_factory=lambda: ["planar", "franchi", "shen", "rajappa"])
    match_arm_length: bool = True  # baselines at the optimized design's mean arm length (the paper's matching)
    tasks: List[str] = field(default_factory=lambda: ["task_b"])
    variants: List[str] = field(default_factory=lambda: ["default"])  # ppo configs, e.g. [default, smooth]; <ppo>+dr trains with sim.randomization
    ppo_overrides: List[str] = field(default_factory=list)  # applied to every variant, e.g. [envs_per_seed=512]
    repeats: int = 8
    cross_task: bool = True
    measure_episodes: int = 4096  # episodes per policy for cross-task and sensitivity evaluations
    sensitivity: SensitivityConfig = field(default_factory=SensitivityConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)

    def validate(self, prefix: str = "compare") -> None:
        for name in ("repeats", "measure_episodes"):
            at_least(f"{prefix}.{name}", getattr(self, name), 1)
        for name in ("tasks", "variants"):
            if not getattr(self, name):
                raise ConfigError(f"{prefix}.{name}", "needs at least one entry")
        if self.optimized.xi is None and (self.optimized.study is None or self.optimized.storage is None):
            raise ConfigError(f"{prefix}.optimized", "give xi, or study and storage of an optimization study")
        if self.optimized.storage is not None:
            check_storage_url(self.optimized.storage, f"{prefix}.optimized.storage")


ConfigStore.instance().store(name="compare_schema", node=CompareConfig)


def optimized_xi(o: OptimizedDesign) -> tuple[list, str]:
    """The design vector and where it comes from, in words for the tables and the report."""
    if o.xi is not None:
        return list(o.xi), "a fixed xi given in the configuration (compare.optimized.xi), not a study's result"
    if o.study is None or o.storage is None:
        raise ConfigError("compare.optimized", "give xi, or study and storage of an optimization study")
    import optuna
    from optuna.trial import TrialState

    from hexdesign.optimize.storage import check_storage

    check_storage(o.storage, "compare.optimized.storage")  # a damaged file or a silent server: one line, nothing written
    try:
        trials = optuna.load_study(study_name=o.study, storage=o.storage).get_trials(states=(TrialState.COMPLETE,))
    except KeyError as e:
        raise ConfigError("compare.optimized.study", f"no study '{o.study}' at {o.storage} ({e})") from None
    feasible = [t for t in trials if t.user_attrs.get("feasible", True)]  # an infeasible 0 is never the result
    if not feasible:
        raise ConfigError("compare.optimized.study", f"study '{o.study}' at {o.storage} has no finished feasible trial")
    best = max(feasible, key=lambda t: (t.value, -t.number))
    return [best.params[k] for k in sorted(best.params)], f"the best feasible trial ({best.number}, {best.value:.2f}) of study '{o.study}'"


def load(group: str, name: str, overrides=()):
    ov = [f"{group}={name}", *(f"{group}.{o}" for o in overrides)]
    return getattr(OmegaConf.to_object(compose(config_name="evaluate", overrides=ov)), group)


def build_designs(cfg: CompareConfig) -> dict:
    from hexdesign.design.mass import arm_lengths

    enc: MirroredEncoding = load("design", cfg.optimized.encoding)
    enc.xi, _ = optimized_xi(cfg.optimized)
    opt = build_airframe(enc, cfg.airframe)
    designs = {cfg.optimized.name: opt}
    target = float(np.mean(arm_lengths(opt.airframe.layout, cfg.airframe.cage_size_m)))
    for name in cfg.baselines:
        b = load("design", name)
        if cfg.match_arm_length:
            b.arm_length_m = target
        designs[name] = build_airframe(b, cfg.airframe)
    return designs, target


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="compare")
@user_errors_exit
def main(dcfg: DictConfig) -> None:
    cfg = load_config(dcfg)["compare"]
    apply_cpu_threads(cfg.sim.cpu_threads)
    out = run_dir()
    built, target_arm = build_designs(cfg)
    airframes = {n: b.airframe for n, b in built.items()}
    tasks = {n: load("task", n) for n in cfg.tasks}
    variants = {n: load("ppo", n.removesuffix(RANDOMIZED_SUFFIX), cfg.ppo_overrides) for n in cfg.variants}
    if any(n.endswith(RANDOMIZED_SUFFIX) for n in cfg.variants) and not cfg.sim.randomization.enabled:
        raise ConfigError("compare.variants", f"{cfg.variants} asks for training with domain randomization ({RANDOMIZED_SUFFIX}) "
                                              "but sim.randomization is off")
    bad = [f for f in cfg.sensitivity.airframe_fields if f not in AIRFRAME_FIELDS]
    if bad:
        raise ConfigError("compare.sensitivity.airframe_fields", f"{bad} are not among {list(AIRFRAME_FIELDS)}")
    nominal = replace(cfg.sim, randomization=RandomizationConfig())  # variants without +dr train the nominal airframe
    make_evaluator = lambda task, ppo, variant="": AirframeEvaluator(task, cfg.motor, cfg.sim if variant.endswith(RANDOMIZED_SUFFIX) else nominal,
                                                                     ppo or PPOConfig(), cfg.evaluation)
    total = len(variants) * len(tasks) * sum(cfg.evaluation.epochs)
    with tqdm(total=total, desc=f"compare {cfg.name}", unit="epoch", dynamic_ncols=True) as bar, logging_redirect_tqdm():
        trained = train_all(airframes, tasks, variants, make_evaluator, cfg.repeats, progress=lambda tr, st: bar.update(1))
    results = compare_table(trained, tasks, make_evaluator, cfg.measure_episodes, cfg.cross_task, cfg.sensitivity)
    summary = summary_table(results)
    results.to_csv(out / "results.csv", index=False)
    summary.to_csv(out / "summary.csv", index=False)
    xi, source = optimized_xi(cfg.optimized)
    md = ["# Comparison " + cfg.name, "", f"Design '{cfg.optimized.name}': {source}.", "", PCT_NOTE, "",
          for_display(summary).to_markdown(index=False, floatfmt=".2f"), ""]
    smooth = smoothing_table(summary, cfg.variants[0], "smooth") if "smooth" in cfg.variants and len(cfg.variants) > 1 else None
    if smooth is not None and len(smooth):
        smooth.to_csv(out / "smoothing.csv", index=False)
        md += ["## Action smoothing", "", for_display(smooth).to_markdown(index=False, floatfmt=".2f"), ""]
    (out / "summary.md").write_text("\n".join(md))
    # figures
    figs = out / "figures"
    figs.mkdir(exist_ok=True)
    for n, af in airframes.items():
        render_airframe(af, cfg.airframe.cage_size_m, cfg.airframe.propeller_radius_m, figs / f"render_{n}.png")
    plot_envelopes(airframes, figs / "envelopes.png", 48)
    plot_bars(summary, figs / "bars")
    if cfg.sensitivity.enabled and (summary["field"] != "").any():
        plot_sensitivity(summary, figs / "sensitivity")
    first_task = cfg.tasks[0]
    trajectories = {}
    for t in trained:
        if t.repeat == 0 and t.variant == cfg.variants[0] and t.train_task == first_task and t.policy is not None:
            ev = make_evaluator(tasks[first_task], None)
            model = ActorCritic.from_states([t.policy]).to(cfg.sim.device)
            trajectories[t.design] = record_trajectory(ev._sim([t.airframe], 1, seed=3, training=False), deterministic_policy(model, 5.0))
    if trajectories:
        plot_trajectories(trajectories, tasks[first_task].gate_size_m, figs / "trajectories")
    poses = {n: pose_table(b.airframe.layout).to_dict(orient="records") for n, b in built.items()}
    write_json(out / "designs.json", {"optimized_xi": xi, "optimized_name": cfg.optimized.name, "optimized_source": source,
                                      "matched_arm_length_m": target_arm,
                                      "mass_kg": {n: a.mass for n, a in airframes.items()}, "poses": poses})
    (out / "compare_config.yaml").write_text(OmegaConf.to_yaml(dcfg))
    run_id = None
    if cfg.tracking.enabled:
        run_id = log_to_mlflow(cfg, out, trained)
    write_json(out / "summary.json", {"name": cfg.name, "designs": list(airframes), "tasks": cfg.tasks, "variants": cfg.variants,
                                      "repeats": cfg.repeats, "mlflow_run_id": run_id, "table": summary.to_dict(orient="records")})
    log.info("%s", for_display(summary).to_string(index=False))
    print_written(out, [f"MLflow run {run_id} in {cfg.tracking.tracking_uri}"] if run_id else [])


def log_to_mlflow(cfg: CompareConfig, out: Path, trained) -> str:
    from mlflow.tracking import MlflowClient

    Path(cfg.tracking.artifact_root).mkdir(parents=True, exist_ok=True)
    c = MlflowClient(cfg.tracking.tracking_uri)
    exp = c.get_experiment_by_name(cfg.tracking.experiment)
    eid = exp.experiment_id if exp else c.create_experiment(cfg.tracking.experiment,
                                                            artifact_location=Path(cfg.tracking.artifact_root).resolve().as_uri())
    parent = c.create_run(eid, run_name=f"compare-{cfg.name}", tags={"hexdesign.kind": "compare"}).info.run_id
    for t in trained:
        child = c.create_run(eid, run_name=f"{t.design}-{t.train_task}-{t.variant}-r{t.repeat}",
                             tags={"mlflow.parentRunId": parent, "hexdesign.design": t.design, "hexdesign.task": t.train_task,
                                   "hexdesign.variant": t.variant}).info.run_id
        c.log_metric(child, "task_performance", t.result.task_performance)
        c.set_terminated(child)
    c.log_artifacts(parent, str(out))
    c.set_terminated(parent)
    return parent


if __name__ == "__main__":
    main()
