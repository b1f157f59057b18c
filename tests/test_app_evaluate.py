import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
TINY = ["evaluation=smoke", "evaluation.seeds=2", "evaluation.epochs=[2,2]", "evaluation.keep=[1,1]",
        "evaluation.ranking_episodes=8", "evaluation.final_episodes=16", "evaluation.log_every=1", "baseline_episodes=8",
        "ppo.envs_per_seed=32", "ppo.minibatch_size=128", "ppo.hidden=[16,16]",
        "tracking=none"]  # tests/test_tracking.py checks the tracked run (into its own tmp store, not outputs/)


def run_evaluate(tmp_path, *overrides, timeout=600):
    return subprocess.run([sys.executable, "-m", "hexdesign.apps.evaluate", f"hydra.run.dir={tmp_path}", *overrides],
                          capture_output=True, text=True, timeout=timeout)


def evaluate_in(out, *overrides):
    from hexdesign.checked_config import app_config
    from hexdesign.evaluation.single import evaluate_airframe

    return evaluate_airframe(app_config("evaluate", overrides), out)


@pytest.mark.timeout(600)
def test_evaluate_writes_summary_policy_and_curves(tmp_path, capsys):
    evaluate_in(tmp_path, "design=franchi", *TINY)
    stderr = capsys.readouterr().err
    s = json.loads((tmp_path / "summary.json").read_text())
    for key in ["task_performance", "gates_crossed_mean", "gates_missed_mean", "crash_rate", "hover_feasible", "seeds",
                "env_steps", "wall_time_s", "device", "untrained", "software"]:
        assert key in s, key
    assert s["env_steps"] == (2 * 2 + 1 * 2) * 32 * 16
    # TINY changes the smoke preset's epochs and episodes (its seeds and keep are smoke's, log_every is no protocol field)
    assert s["evaluation"] == "smoke (modified: epochs=[2, 2], ranking_episodes=8, final_episodes=16)"
    assert s["evaluation_modified"] == {"epochs": [2, 2], "ranking_episodes": 8, "final_episodes": 16}
    assert [x["seed"] for x in s["seeds"]] == [0, 1] and sum(x["kept"] for x in s["seeds"]) == 1
    kept = next(x for x in s["seeds"] if x["kept"])
    assert kept["epochs"] == 4 and len(kept["task_performance"]) == 2
    policy = torch.load(tmp_path / "policy.pt", weights_only=True)
    assert policy["seed"] == kept["seed"] and policy["actor.weights.0"].shape == (15, 16)
    assert policy["trained_on"] == {"design": "franchi", "task": "smoke", "n_motors": 6, "dt_s": 0.01, "speed_min_rps": 83.0,
                                    "speed_max_rps": 400.0}  # what play and export read of it
    from hexdesign.viz.play import warn_if_flown_elsewhere

    warn_if_flown_elsewhere(policy["trained_on"], "franchi", "smoke")
    assert capsys.readouterr().err == ""
    warn_if_flown_elsewhere(policy["trained_on"], "planar", "smoke")
    assert capsys.readouterr().err == "warning: the policy was trained for design 'franchi' (flown: 'planar')\n"
    from hexdesign.sim2real.export import DeployedPolicy, write_conventions

    text = write_conventions(tmp_path / "POLICY.md", DeployedPolicy(policy), 83.0, 500.0, policy["trained_on"]).read_text()
    assert "(83 - 400, as trained, for franchi on smoke)" in text and "trained at 100 Hz" in text
    assert "obs_norm.mean" in policy and (tmp_path / "training_curves.png").stat().st_size > 5000
    assert (tmp_path / "render.png").stat().st_size > 5000 and (tmp_path / "envelope.png").stat().st_size > 5000  # the airframe
    assert "it/s" in stderr or "epoch/s" in stderr  # the progress bar
    curves = pd.read_csv(tmp_path / "training_curves.csv")
    assert set(curves.seed) == {0, 1} and len(curves) == 4 + 2  # every epoch logged: 2 runs x 2, then 1 x 2
    assert {"epoch", "lr", "reward", "crossed", "missed", "crashes", "gate_distance"} <= set(curves.columns)


@pytest.mark.parametrize("overrides,label", [
    (["evaluation=smoke"], "smoke"),
    (["evaluation=smoke", "evaluation.log_every=1", "evaluation.seeds=2"], "smoke"),  # smoke's own seeds; curves' resolution only
    (["evaluation=smoke", "evaluation.epochs=[5,5]"], "smoke (modified: epochs=[5, 5])"),
    (["evaluation=quick", "evaluation.seeds=2", "evaluation.first_seed=3"], "quick (modified: seeds=2, first_seed=3)"),
    (["evaluation.final_episodes=100"], "paper (modified: final_episodes=100)"),  # the default protocol
    (["evaluation=smoke", "evaluation.name=tiny", "evaluation.epochs=[5,5]"], "tiny"),  # a name of the user's: no preset to differ from
])
def test_the_protocol_named_in_the_summary_says_what_the_command_line_changed(overrides, label):
    """summary.json's evaluation kept the preset's name when its fields were overridden, naming a protocol that did not
    run: the changed fields are named beside it (and listed in evaluation_modified)."""
    from hexdesign.checked_config import app_config
    from hexdesign.evaluation.config import changed_from_preset, protocol_label

    p = app_config("evaluate", overrides).evaluation
    assert protocol_label(p, changed_from_preset(p)) == label


@pytest.mark.timeout(660)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_evaluate_rejects_a_bad_protocol_without_writing(tmp_path):
    r = run_evaluate(tmp_path / "o", *TINY, "evaluation.keep=[3,1]")
    assert r.returncode == 2 and "evaluation.keep" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o" / "summary.json").exists()


@pytest.mark.timeout(900)
@pytest.mark.slow
def test_smoke_evaluation_learns_clearly_better_than_untrained(tmp_path):
    """The acceptance run: evaluation=smoke on 2 CPU cores in under 10 minutes."""
    evaluate_in(tmp_path, "evaluation=smoke")
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["wall_time_s"] < 600
    assert s["gates_crossed_mean"] > s["untrained"]["gates_crossed_mean"] + 2.0
    assert s["task_performance"] > s["untrained"]["task_performance"] + 2.0


@pytest.mark.timeout(960)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_a_baseline_sweep_runs_through_the_submitit_local_launcher(tmp_path):
    """Two baselines the collision repair leaves alone (franchi's repair search alone took 7-30 s of a job)."""
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.evaluate", "-m", "--config-dir", "sweeps", "+sweep=baselines_local",
                        "design=planar,rajappa", f"hydra.sweep.dir={tmp_path}", *TINY],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    summaries = sorted(tmp_path.glob("*/summary.json"))
    assert [json.loads(p.read_text())["design"] for p in summaries] == ["planar", "rajappa"]
    assert list(tmp_path.glob(".submitit/*/*_log.out"))  # the jobs really went through submitit


@pytest.mark.parametrize("swept,job", [(["evaluation.seeds=2,0"], "job 1: design=planar evaluation.seeds=0"),
                                       (["design=planar,franchi", "evaluation.seeds=0"], "all 2 jobs of the sweep")])
def test_a_sweep_with_one_impossible_job_launches_none_and_writes_nothing(tmp_path, swept, job):
    """On Slurm each job would queue, start on its node and fail there: every job's config is checked first."""
    sweep = tmp_path / "sweep"
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.evaluate", "-m", "--config-dir", f"{ROOT}/sweeps", "+sweep=baselines_local",
                        f"hydra.sweep.dir={sweep}", *[t for t in TINY if not t.startswith("evaluation.seeds=")], *swept],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 2, r.stderr[-3000:]
    assert r.stderr.strip().splitlines() == [f"error: evaluation.seeds: must be at least 1, got 0 ({job}); nothing was launched"]
    assert not sweep.exists() and not list(tmp_path.iterdir()), sorted(tmp_path.rglob("*"))
