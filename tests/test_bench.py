"""Each benchmark target runs end to end at toy sizes and writes its table (the figures live in BENCHMARKS.md)."""

import json
import subprocess
import sys

import pytest

from hexdesign import provenance

TINY_PPO = ["ppo.envs_per_seed=32", "ppo.minibatch_size=128", "ppo.hidden=[8,8]"]


@pytest.mark.parametrize("args,key", [
    (["target=sim", "sizes=[64,128]", "steps=3"], "results"),
    (["target=repair", "repair_designs=2"], "median_s"),
    (["target=train", "train_runs=[1,2]", "train_epochs=1", *TINY_PPO], "results"),
    (["target=policy"], "c_us_per_call"),
    (["target=batch", "batch_q=2", "evaluation.seeds=1", "evaluation.epochs=[1]", "evaluation.keep=[1]",
      "evaluation.ranking_episodes=4", "evaluation.final_episodes=4", *TINY_PPO], "speedup"),
    (["target=gain", "gain_repeats=1", "gain_budget_epochs=2400", "gain_dim=3", "gain_sampler=tpe"], "rows"),
    (["target=gain", "gain_repeats=1", "gain_budget_epochs=1600", "gain_dim=3", "gain_sampler=gp", "gain_configs=[baseline,both]"], "rows"),
])
@pytest.mark.timeout(600)
def test_bench_target_writes_its_summary(tmp_path, args, key):
    import torch

    from hexdesign.bench.run import run_bench
    from hexdesign.checked_config import app_config

    threads = torch.get_num_threads()
    try:
        run_bench(app_config("bench", args), tmp_path)
    finally:
        torch.set_num_threads(threads)  # target=repair times on one thread
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["software"] == provenance.software()  # every app's result names its packages
    assert key in s and s["device_name"]


def test_sampler_timings_cover_every_stage_kind():
    from hexdesign.bench.samplers import bench_samplers

    rows = bench_samplers(sizes=(10,), dim=3, repeats=1)
    assert {r["sampler"] for r in rows} == {"random", "sobol", "tpe", "gp", "cmaes"} and all(r["s_per_suggestion"] > 0 for r in rows)


def test_an_unknown_target_is_named():
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.bench", "target=nope"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "target" in r.stderr


@pytest.mark.parametrize("override,field", [("chaos_variant=nope", "chaos_variant"), ("chaos_signal=term", "chaos_signal"),
                                            ("chaos_evaluations=5", "chaos_evaluations")])
def test_a_bad_chaos_setting_is_named_before_any_worker_starts(tmp_path, override, field):
    from hexdesign.bench.run import run_bench
    from hexdesign.checked_config import app_config
    from hexdesign.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        run_bench(app_config("bench", ["target=chaos", override]), tmp_path)
    assert e.value.field == field and override.split("=")[1] in str(e.value)
    assert not (tmp_path / "chaos").exists()
