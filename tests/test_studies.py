"""Comparisons and reports: arm-length matching, table statistics, figures, the smoke preset and its page."""

import json
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

from hexdesign.design.build import design_layout
from hexdesign.design.mass import arm_lengths
from hexdesign.sim.config import TaskConfig
from hexdesign.studies.compare import SensitivityConfig, compare_table, scaled_airframe, scaled_task, train_all
from hexdesign.studies.tables import for_display, smoothing_table, summary_table


@pytest.mark.parametrize("name", ["planar", "franchi", "shen", "rajappa", "planar_quad"])
def test_arm_length_matching_gives_the_target_mean_arm_length(design_of, constants, name):
    d = design_of(name)
    d.arm_length_m = 0.1234
    assert np.mean(arm_lengths(design_layout(d, constants), constants.cage_size_m)) == pytest.approx(0.1234, abs=1e-9)


def test_summary_statistics_against_a_direct_computation():
    rng = np.random.default_rng(0)
    rows = [{"design": d, "variant": "default", "train_task": "task_b", "eval_task": "task_b", "field": "", "scale": 1.0,
             "repeat": r, "task_performance": v} for d, mu in [("a", 20.0), ("b", 25.0)] for r, v in enumerate(rng.normal(mu, 2, 5))]
    df = pd.DataFrame(rows)
    s = summary_table(df).set_index("design")
    for d in ("a", "b"):
        v = df[df.design == d].task_performance.to_numpy()
        assert s.loc[d, "mean"] == pytest.approx(v.mean()) and s.loc[d, "std"] == pytest.approx(v.std(ddof=1))
        assert s.loc[d, "median"] == pytest.approx(np.median(v)) and s.loc[d, "n"] == 5
    best = max(s["mean"])
    assert s.loc["a", "gap_to_best_pct"] == pytest.approx(100 * (best - s.loc["a", "mean"]) / best)
    assert s.loc["a", "gap_to_best"] == pytest.approx(best - s.loc["a", "mean"])
    assert s["gap_to_best_pct"].min() == 0.0


@pytest.mark.parametrize("best", [-47.6, 0.0])
def test_gaps_to_a_negative_or_zero_best_are_in_units_and_no_percentage(best):
    df = pd.DataFrame([{"design": d, "variant": "default", "train_task": "t", "eval_task": "t", "field": "", "scale": 1.0, "repeat": 0,
                        "task_performance": v} for d, v in [("a", best), ("b", best - 20.0)]])
    s = summary_table(df).set_index("design")
    assert s.loc["b", "gap_to_best"] == pytest.approx(20.0) and s.loc["a", "gap_to_best"] == 0.0
    assert s["gap_to_best_pct"].isna().all()  # undefined, never 2450 % or 0
    shown = for_display(s.reset_index())
    assert "gap_to_best_pct" not in shown and not shown.isna().all().any()  # no all-NaN column reaches a reader


def test_smoothing_table_gives_the_relative_drop():
    s = pd.DataFrame([{"variant": v, "train_task": "t", "eval_task": "t", "field": "", "scale": 1.0, "design": "x", "mean": m}
                      for v, m in [("default", 30.9), ("smooth", 27.8)]])
    t = smoothing_table(s)
    assert t["drop_pct"].iloc[0] == pytest.approx(100 * (30.9 - 27.8) / 30.9) and t["drop"].iloc[0] == pytest.approx(3.1)


def test_smoothing_drop_of_a_zero_score_is_a_difference_and_n_a():
    s = pd.DataFrame([{"variant": v, "train_task": "t", "eval_task": "t", "field": "", "scale": 1.0, "design": d, "mean": m}
                      for v, d, m in [("default", "x", 0.0), ("smooth", "x", -2.0), ("default", "y", 10.0), ("smooth", "y", 8.0)]])
    shown = for_display(smoothing_table(s)).set_index("design")
    assert shown.loc["x", "drop"] == 2.0 and shown.loc["x", "drop_pct"] == "n/a" and shown.loc["y", "drop_pct"] == "20.0"


def test_scaled_tasks_scale_scalars_and_both_ends_of_ranges():
    t = scaled_task(TaskConfig(), "jump_lateral_m", 1.25)
    assert t.jump_lateral_m == pytest.approx([0.625, 0.875])
    assert scaled_task(TaskConfig(), "jump_probability", 1.25).jump_probability == pytest.approx(0.0625)


def test_airframe_sensitivity_measures_every_variant_on_the_same_scaled_airframes(design_of, constants):
    """Variants (e.g. default and default+dr) reach the evaluator by name for training; the sensitivity rows
    airframe.<field> measure every trained policy on the same airframes with that field scaled."""
    from dataclasses import replace

    import torch

    from hexdesign.design.build import build_airframe
    from hexdesign.evaluation.halving import EvaluationResult
    from hexdesign.evaluation.performance import EpisodeStats
    from hexdesign.sim.config import SimConfig

    af = build_airframe(design_of("planar"), constants).airframe
    assert scaled_airframe(af, "mass", 1.2).mass == pytest.approx(1.2 * af.mass) and scaled_airframe(af, "mass", 1.2).k_f == af.k_f
    np.testing.assert_allclose(scaled_airframe(af, "inertia", 0.9).inertia, 0.9 * af.inertia)
    with pytest.raises(ValueError):
        scaled_airframe(af, "arm_length", 1.1)
    seen, measured = [], []

    class FakeEvaluator:
        def __init__(self, variant):
            self.variant = variant
            self.sim_cfg = SimConfig()

        def evaluate_many(self, afs, progress=None, seed_offsets=None):
            seen.append(self.variant)
            return [EvaluationResult(task_performance=1.0, policy=None) for _ in afs]

        def measure_runs(self, afs, model, episodes, seed):
            measured.append([a.mass for a in afs])
            v = torch.tensor([a.mass for a in afs])
            return EpisodeStats(v, v, v * 0, v * 0, episodes)

    trained = train_all({"planar": af}, {"task_b": TaskConfig()}, {"default": None, "default+dr": None},
                        lambda task, ppo, variant=None: FakeEvaluator(variant), repeats=1)
    assert seen == ["default", "default+dr"]
    trained = [replace(t, policy={"fake": True}) for t in trained]
    import hexdesign.studies.compare as cmp

    orig = cmp.ActorCritic.from_states
    cmp.ActorCritic.from_states = staticmethod(lambda states: torch.nn.Linear(1, 1))
    try:
        df = compare_table(trained, {"task_b": TaskConfig()}, lambda task, ppo, variant=None: FakeEvaluator(variant), 8, False,
                           SensitivityConfig(fields=[], scales=[1.0, 1.25], airframe_fields=["mass"]))
    finally:
        cmp.ActorCritic.from_states = orig
    rows = df[df.field == "airframe.mass"]
    assert sorted(rows.variant) == ["default", "default+dr"] and np.allclose(rows.task_performance, 1.25 * af.mass)
    assert measured == [[1.25 * af.mass], [1.25 * af.mass]]  # each variant's policy on the same scaled airframe


def test_each_batch_of_a_comparison_keeps_its_own_checkpoint(tmp_path, design_of, constants):
    from hexdesign.design.build import build_airframe
    from hexdesign.evaluation.halving import EvaluationResult

    af = build_airframe(design_of("planar"), constants).airframe
    files = []

    class FakeEvaluator:
        def evaluate_many(self, afs, progress=None, seed_offsets=None, checkpoint=None):
            files.append(checkpoint)
            return [EvaluationResult(task_performance=1.0, policy=None) for _ in afs]

    train_all({"planar": af}, {"task_a": TaskConfig(), "task_b": TaskConfig()}, {"default": None, "default+dr": None},
              lambda task, ppo, variant=None: FakeEvaluator(), repeats=2, checkpoint_dir=tmp_path)
    assert [f.name for f in files] == ["default-task_a.pt", "default-task_b.pt", "default+dr-task_a.pt", "default+dr-task_b.pt"]
    assert all(f.parent == tmp_path for f in files)
    files.clear()
    train_all({"planar": af, "franchi": af}, {"task_b": TaskConfig()}, {"default": None}, lambda task, ppo, variant=None: FakeEvaluator(),
              repeats=2, checkpoint_dir=tmp_path, batching="per_design")
    assert [f.name for f in files] == ["default-task_b-planar.pt", "default-task_b-franchi.pt"]


def test_a_comparison_per_design_gives_each_design_its_result_alone_and_resumes_each(tmp_path, design_of, constants, monkeypatch):
    """per_design trains each design's repeats as a batch of their own: each design gets the result it gets compared
    alone (CPU, bitwise; in one batch of all, the simulator's random streams follow a run's place in the batch), and a
    comparison killed in its second batch keeps the first batch's training and resumes the second from its boundary."""
    from hexdesign.design.build import build_airframe
    from hexdesign.evaluation.config import EvaluationConfig
    from hexdesign.evaluation.halving import AirframeEvaluator
    from hexdesign.rl.ppo import BatchedPPO
    from hexdesign.sim.config import MotorConfig, SimConfig
    from tests.rlutil import tiny_cfg
    from tests.test_evaluation_resume import Killed, dies_at_epoch

    protocol = EvaluationConfig(name="tiny", seeds=2, epochs=[2, 2], keep=[1, 1], ranking_episodes=16, final_episodes=32)
    designs = {n: build_airframe(design_of(n), constants).airframe for n in ("planar", "franchi")}
    ev = lambda task, ppo, variant=None: AirframeEvaluator(TaskConfig(gate_size_m=1.5, jump_probability=0.0), MotorConfig(), SimConfig(),
                                                           tiny_cfg(envs_per_seed=16, minibatch_size=32), protocol)
    run = lambda batching, folder, names=tuple(designs): [
        (t.design, t.repeat, t.result.task_performance, t.result.seeds) for t in
        train_all({n: designs[n] for n in names}, {"task_b": TaskConfig()}, {"default": None}, ev, repeats=2,
                  checkpoint_dir=tmp_path / folder, batching=batching)]
    per_design = run("per_design", "p")
    assert per_design == run("together", "planar", ["planar"]) + run("together", "franchi", ["franchi"])
    assert run("together", "t") != per_design  # (the comparison is not vacuous: batched together, franchi's streams differ)
    epochs = []
    train_epoch = dies_at_epoch(monkeypatch, sum(protocol.epochs) + protocol.epochs[0] + 1, epochs)  # franchi's 2nd stage
    with pytest.raises(Killed):
        run("per_design", "k")
    assert sorted(f.name for f in (tmp_path / "k").glob("*.pt")) == ["default-task_b-franchi.pt", "default-task_b-planar.pt"]
    epochs.clear()
    monkeypatch.setattr(BatchedPPO, "train_epoch", lambda self: epochs.append(self.epoch) or train_epoch(self))
    assert run("per_design", "k") == per_design
    assert epochs == list(range(protocol.epochs[0], sum(protocol.epochs)))  # planar not again, franchi from its boundary


def test_each_figure_draws_from_a_tiny_fixture(tmp_path, design_of, constants):
    from hexdesign.design.build import build_airframe
    from hexdesign.viz.airframe import plot_envelopes, render_airframe
    from hexdesign.viz.compare import plot_bars, plot_sensitivity, plot_trajectories
    from hexdesign.viz.study import plot_best_so_far

    rows = [{"variant": "default", "train_task": "task_b", "eval_task": e, "field": f, "scale": sc, "design": d, "mean": m, "std": 1.0,
             "median": m, "n": 2, "gap_to_best_pct": 0.0}
            for e in ("task_b", "task_a") for d, m in (("opt", 5.0), ("planar", 3.0)) for f, sc in (("", 1.0), ("jump_probability", 1.25))]
    summary = pd.DataFrame(rows)
    hist = pd.DataFrame({"evaluation": [1, 2, 3], "stage": ["bo", "bo", "cmaes"], "task_performance": [1.0, 3.0, 2.0]})
    hist["best_so_far"] = hist["task_performance"].cummax()
    af = build_airframe(design_of("franchi"), constants).airframe
    tr = {"opt": {"pos": np.c_[np.linspace(-1, 1, 20), np.zeros(20), np.zeros(20)], "gates": np.zeros((20, 3))}}
    made = [*plot_bars(summary, tmp_path / "bars"), *plot_sensitivity(summary, tmp_path / "sens"),
            *plot_trajectories(tr, 0.5, tmp_path / "traj"), plot_best_so_far(hist, tmp_path / "best.png", 2.0),
            render_airframe(af, constants.cage_size_m, constants.propeller_radius_m, tmp_path / "r.png"),
            plot_envelopes({"franchi": af}, tmp_path / "env.png", 12)]
    assert {p.suffix for p in made} == {".png", ".svg"}
    assert all(p.stat().st_size > 3000 for p in made)


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHECK = ("<script>window.addEventListener('load',()=>{const ok=[...document.images].length>0"
         "&&[...document.images].every(i=>i.complete&&i.naturalWidth>0);document.title=ok?'ALL_IMAGES_LOADED':'BROKEN_IMAGE';});</script>")


@pytest.mark.timeout(1500)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_compare_smoke_runs_and_its_report_opens_with_every_figure(tmp_path):
    from hexdesign.checked_config import app_config
    from hexdesign.studies.comparison import run_comparison
    from hexdesign.studies.report_run import make_report

    # the shipped preset with its trainings cut short (this test is about the outputs: every table, figure and run)
    shorter = ["compare.ppo_overrides=['envs_per_seed=32','minibatch_size=128']", "compare.evaluation.epochs=[4]",
               "compare.evaluation.ranking_episodes=8", "compare.evaluation.final_episodes=16", "compare.measure_episodes=16"]
    (tmp_path / "cmp" / "figures").mkdir(parents=True)  # an earlier comparison's figure in the folder: not this one's
    (tmp_path / "cmp" / "figures" / "render_other.png").write_bytes(b"old")
    run_comparison(app_config("compare", ["compare=smoke", f"compare.tracking.tracking_uri=sqlite:///{tmp_path}/ml.db",
                                          f"compare.tracking.artifact_root={tmp_path}/art", *shorter])["compare"], tmp_path / "cmp")
    assert not (tmp_path / "cmp" / "figures" / "render_other.png").exists()
    s = json.loads((tmp_path / "cmp" / "summary.json").read_text())
    assert s["designs"] == ["fixed_xi", "planar", "franchi"] and s["mlflow_run_id"]
    from hexdesign import provenance

    assert s["software"] == provenance.software()  # the package set that produced the comparison
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{tmp_path}/ml.db")  # one child run per design x task x variant x repeat, the study's schema
    kids = mlflow.search_runs(experiment_names=["hexdesign"], filter_string=f"tags.mlflow.parentRunId = '{s['mlflow_run_id']}'")
    assert len(kids) == 3 * 2 * 2 * 2 and set(kids["params.design"]) == {"fixed_xi", "planar", "franchi"}
    assert kids.loc[kids["params.design"] == "fixed_xi", "params.x00"].astype(float).eq(0.2).all()
    assert kids[["metrics.on_smoke.task_performance", "metrics.on_task_b.task_performance"]].notna().all().all()
    assert "not a study's result" in json.loads((tmp_path / "cmp" / "designs.json").read_text())["optimized_source"]
    table = pd.read_csv(tmp_path / "cmp" / "summary.csv").fillna("")
    assert {"task_a", "task_b", "smoke"} >= set(table["eval_task"]) and (table["field"] != "").any()
    assert (table.groupby(["variant", "train_task", "eval_task", "field", "scale"]).size() == 3).all()
    figs = {p.name for p in (tmp_path / "cmp" / "figures").iterdir()}
    assert {"bars.png", "bars.svg", "sensitivity.png", "trajectories.png", "envelopes.png", "render_fixed_xi.png"} <= figs
    assert "gap_to_best" in table
    md = (tmp_path / "cmp" / "summary.md").read_text()
    assert "nan" not in md.lower() and "fixed xi given in the configuration" in md
    sig = pd.read_csv(tmp_path / "cmp" / "significance.csv").fillna({"field": ""})  # the optimized design against each baseline
    assert set(sig["design"]) == {"planar", "franchi"} and (sig["optimized"] == "fixed_xi").all()
    assert len(sig) == 2 * len(table) // 3 and "## Significance" in md and len(s["significance"]) == len(sig)
    # the report from the MLflow run id, as a user shares it
    make_report(app_config("report", [f"compare_run={s['mlflow_run_id']}", f"tracking_uri=sqlite:///{tmp_path}/ml.db"]), tmp_path / "rep")
    page = (tmp_path / "rep" / "report.html").read_text()
    assert page.count("<img") >= len([f for f in figs if f.endswith(".png")]) and "Motor poses" in page
    assert "<figcaption><b>bars.png</b>: Task performance per design" in page and ">nan<" not in page.lower()
    assert "<h3>Significance</h3>" in page and "Mann-Whitney" in page
    assert "360.0" not in page.split("Motor poses")[1].split("</table>")[0]  # angles in [0, 360)
    assert (tmp_path / "rep" / "report.md").exists()
    if CHROMIUM is None:
        pytest.skip("headless Chromium not installed (apt-get install chromium); the page was checked without a browser")
    probe = tmp_path / "rep" / "probe.html"
    probe.write_text(page.replace("</body>", CHECK + "</body>"))
    dom = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                          "--disable-background-networking", "--disable-component-update", "--disable-sync",
                          f"--user-data-dir={tmp_path}/chrome", "--virtual-time-budget=10000", "--dump-dom", probe.as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    assert "<title>ALL_IMAGES_LOADED</title>" in dom
    # a screenshot of the page as a reader sees it, kept beside the report (and in pytest's tmp dir)
    shot = tmp_path / "rep" / "report_screenshot.png"
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync", f"--user-data-dir={tmp_path}/chrome2", "--hide-scrollbars",
                    "--window-size=1200,3000", "--force-device-scale-factor=1", f"--screenshot={shot}", (tmp_path / "rep" / "report.html").as_uri()],
                   capture_output=True, text=True, timeout=120)
    from PIL import Image

    with Image.open(shot) as im:
        lo, hi = im.convert("L").getextrema()
        assert im.size[0] == 1200 and hi - lo > 100  # rendered, not blank


def test_the_quadrotor_comparison_matches_the_planar_quadrotor_to_the_optimized_arms():
    from hydra import compose
    from omegaconf import OmegaConf

    from hexdesign.studies.compare_designs import build_designs
    from tests.conftest import hydra_configs

    with hydra_configs():
        cfg = OmegaConf.to_object(compose("compare", overrides=["compare=smoke", "compare.optimized.encoding=quad10",
                                                                "compare.optimized.xi=[0.3,0.5,0.5,0.5,0.5,0.3,0.5,0.5,0.5,0.5]",
                                                                "compare.baselines=[planar_quad]"]).compare)
        built, target = build_designs(cfg)
    assert list(built) == ["fixed_xi", "planar_quad"]
    assert built["fixed_xi"].airframe.n_motors == 4 and built["planar_quad"].airframe.n_motors == 4
    quad = built["planar_quad"].airframe
    assert np.mean(arm_lengths(quad.layout, cfg.airframe.cage_size_m)) == pytest.approx(target, rel=1e-6)
