"""`hexdesign-compare`'s core: train every design on every task and variant, measure them across tasks and
task variations, write the tables, figures and designs, and log the comparison to MLflow."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, replace
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from hexdesign import provenance
from hexdesign.design.describe import describe_layout
from hexdesign.evaluation.halving import AirframeEvaluator
from hexdesign.files import write_csv, write_json, write_text
from hexdesign.options import load_option
from hexdesign.rl.config import PPOConfig
from hexdesign.rl.networks import ActorCritic
from hexdesign.sim.config import RandomizationConfig
from hexdesign.studies.compare import compare_table, train_all
from hexdesign.studies.compare_config import RANDOMIZED_SUFFIX, CompareConfig
from hexdesign.studies.compare_designs import build_designs, optimized_xi
from hexdesign.studies.poses import pose_table
from hexdesign.studies.significance import NOTE as SIGNIFICANCE_NOTE
from hexdesign.studies.significance import for_display as significance_display
from hexdesign.studies.significance import significance_table
from hexdesign.studies.tables import PCT_NOTE, for_display, smoothing_table, summary_table


@dataclass
class Comparison:
    summary: pd.DataFrame  # one row per design, task, variant (and task variation): the comparison's table
    results: pd.DataFrame  # one row per trained policy and measurement
    mlflow_run_id: str | None


def write_figures(cfg: CompareConfig, out: Path, airframes: dict, summary: pd.DataFrame, trained, tasks: dict, make_evaluator) -> None:
    """figures/: renders, envelopes, bars, sensitivity, and the first task's trajectories of each design's first policy."""
    from hexdesign.viz.airframe import plot_envelopes, render_airframe
    from hexdesign.viz.compare import plot_bars, plot_sensitivity, plot_trajectories

    figs = out / "figures"
    if figs.is_dir():  # the figures of a comparison run earlier in this folder (other designs, no sensitivity): not this one's
        shutil.rmtree(figs)
    figs.mkdir()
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
            model = ActorCritic.from_states([t.policy]).to(cfg.sim.device)
            trajectories[t.design] = make_evaluator(tasks[first_task], None).trajectory(t.airframe, model, seed=3)
    if trajectories:
        plot_trajectories(trajectories, tasks[first_task].gate_size_m, figs / "trajectories")


def run_comparison(cfg: CompareConfig, out: Path, dcfg: DictConfig | None = None) -> Comparison:
    """cfg: a CompareConfig; dcfg: the composed config, kept as compare_config.yaml (default: cfg's fields)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    built, target_arm = build_designs(cfg)
    airframes = {n: b.airframe for n, b in built.items()}
    tasks = {n: load_option("task", n) for n in cfg.tasks}
    variants = {n: load_option("ppo", n.removesuffix(RANDOMIZED_SUFFIX), cfg.ppo_overrides) for n in cfg.variants}
    nominal = replace(cfg.sim, randomization=RandomizationConfig())  # variants without +dr train the nominal airframe
    make_evaluator = lambda task, ppo, variant="": AirframeEvaluator(task, cfg.motor, cfg.sim if variant.endswith(RANDOMIZED_SUFFIX) else nominal,
                                                                     ppo or PPOConfig(), cfg.evaluation)
    total = len(variants) * len(tasks) * sum(cfg.evaluation.epochs) * (len(airframes) if cfg.batching == "per_design" else 1)
    with tqdm(total=total, desc=f"compare {cfg.name}", unit="epoch", dynamic_ncols=True) as bar:
        trained = train_all(airframes, tasks, variants, make_evaluator, cfg.repeats, progress=lambda tr, st: bar.update(1),
                            checkpoint_dir=out / "checkpoints", batching=cfg.batching)  # the same hydra.run.dir resumes a killed comparison
    results = compare_table(trained, tasks, make_evaluator, cfg.measure_episodes, cfg.cross_task, cfg.sensitivity)
    summary = summary_table(results)
    write_csv(results, out / "results.csv")
    write_csv(summary, out / "summary.csv")
    significance = significance_table(results, cfg.optimized.name)
    write_csv(significance, out / "significance.csv")
    xi, source = optimized_xi(cfg.optimized)
    descriptions = {n: describe_layout(a.layout) for n, a in airframes.items()}
    md = ["# Comparison " + cfg.name, "", f"Design '{cfg.optimized.name}': {source}.", "",
          *[f"- {n}: {d}" for n, d in descriptions.items()], "", PCT_NOTE, "",
          for_display(summary).to_markdown(index=False, floatfmt=".2f"), ""]
    smooth = smoothing_table(summary, cfg.variants[0], "smooth") if "smooth" in cfg.variants and len(cfg.variants) > 1 else None
    (out / "smoothing.csv").unlink(missing_ok=True)  # an earlier comparison's in this folder: the report would show it
    if smooth is not None and len(smooth):
        write_csv(smooth, out / "smoothing.csv")
        md += ["## Action smoothing", "", for_display(smooth).to_markdown(index=False, floatfmt=".2f"), ""]
    if len(significance):
        md += ["## Significance", "", SIGNIFICANCE_NOTE, "", significance_display(significance).to_markdown(index=False), ""]
    write_text(out / "summary.md", "\n".join(md))
    write_figures(cfg, out, airframes, summary, trained, tasks, make_evaluator)
    poses = {n: pose_table(b.airframe.layout).to_dict(orient="records") for n, b in built.items()}
    write_json(out / "designs.json", {"optimized_xi": xi, "optimized_name": cfg.optimized.name, "optimized_source": source,
                                      "matched_arm_length_m": target_arm,
                                      "thrust_directions": descriptions,
                                      "mass_kg": {n: a.mass for n, a in airframes.items()}, "poses": poses})
    write_text(out / "compare_config.yaml", OmegaConf.to_yaml(OmegaConf.structured(cfg) if dcfg is None else dcfg))
    run_id = None
    if cfg.tracking.enabled:
        from hexdesign.tracking.runs import log_comparison, run_key

        yaml = OmegaConf.to_yaml(OmegaConf.structured(cfg) if dcfg is None else dcfg, resolve=True)
        # one MLflow run per comparison: run again in its folder (resumed, or finished), it continues the run it started
        run_id = log_comparison(cfg.tracking, cfg.name, out, trained, built, {cfg.optimized.name: xi}, results,
                                context={"evaluation": cfg.evaluation.name}, config_yaml=yaml, key=run_key(out, cfg))
    write_json(out / "summary.json", {"name": cfg.name, "designs": list(airframes), "tasks": cfg.tasks, "variants": cfg.variants,
                                      "repeats": cfg.repeats, "mlflow_run_id": run_id, "table": summary.to_dict(orient="records"),
                                      "significance": significance.to_dict(orient="records"), "software": provenance.software()})
    return Comparison(summary, results, run_id)
