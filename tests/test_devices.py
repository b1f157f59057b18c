import json
import subprocess
import sys

import pytest

from hexdesign.errors import ConfigError
from hexdesign.optimize.devices import assign_devices


def test_jobs_are_pinned_to_distinct_devices_unless_configured():
    assert assign_devices(4, ["cuda:0", "cuda:1", "cuda:2", "cuda:3"]) == ["cuda:0", "cuda:1", "cuda:2", "cuda:3"]
    assert assign_devices(2, ["cuda:0", "cuda:1", "cuda:2"]) == ["cuda:0", "cuda:1"]
    assert assign_devices(4, ["cuda:0", "cuda:1"], jobs_per_device=2) == ["cuda:0", "cuda:0", "cuda:1", "cuda:1"]
    with pytest.raises(ConfigError, match="optimizer.batch_size"):
        assign_devices(3, ["cuda:0", "cuda:1"])
    with pytest.raises(ConfigError, match="twice"):
        assign_devices(2, ["cuda:0", "cuda:0"])


@pytest.mark.timeout(660)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_the_sweeper_pins_each_job_of_a_batch_and_records_its_device(tmp_path):
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.optimize", "-m", "experiment=analytic", "hydra/sweeper=hexdesign",
                        "hydra/launcher=joblib", "hydra.launcher.n_jobs=3", "optimizer.batch_size=3",
                        "hydra.sweeper.devices=[cpu:0,cpu:1,cpu:2]", f"optimizer.storage=sqlite:///{tmp_path}/s.db",
                        f"hydra.sweep.dir={tmp_path}/sw", "optimizer.stages=[{name: rand, kind: random, budget: 6}]"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    devices = [json.loads((tmp_path / "sw" / str(i) / "outcome.json").read_text())["params"]["device"] for i in range(6)]
    assert devices == ["cpu:0", "cpu:1", "cpu:2"] * 2  # each batch spread over the three devices, one job each


def test_the_sweeper_refuses_more_jobs_than_device_slots(tmp_path):
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.optimize", "-m", "experiment=analytic", "hydra/sweeper=hexdesign",
                        "optimizer.batch_size=3", "hydra.sweeper.devices=[cpu:0,cpu:1]", f"optimizer.storage=sqlite:///{tmp_path}/s.db",
                        f"hydra.sweep.dir={tmp_path}/sw"], capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "optimizer.batch_size" in r.stderr


ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("extra,field", [(["sim.device=cuda"], "sim.device"),
                                         ([f"--config-dir={ROOT / 'sweeps'}", "+sweep=optimize_multigpu"], "hydra.sweeper.devices")])
def test_a_local_sweep_on_a_device_this_machine_lacks_starts_no_job_and_claims_no_trial(tmp_path, extra, field):
    """Its jobs would each be refused after the study claimed their trials (left RUNNING until the next run closes them)
    and, for the multi-GPU sweep, after four worker processes started: the sweeper checks the devices first."""
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has a GPU")
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.optimize", "-m", *extra, "experiment=analytic", "hydra/sweeper=hexdesign",
                        f"optimizer.storage=sqlite:///{tmp_path}/s.db", f"hydra.sweep.dir={tmp_path}/sw"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip().splitlines()[-1].startswith(f"error: {field}: 'cuda"), r.stderr[-2000:]
    assert not (tmp_path / "s.db").exists() and not (tmp_path / "sw").exists()


@pytest.mark.parametrize("device", ["cpu", "cuda", "cuda:0", "cuda:12", "cpu:3", "gpu", "mps", "cuda:", "cuda:-1", "CUDA", " cuda",
                                    "cuda:0 ", "cuda:x", "", "cuda:1:2", "cuda0", "meta", "cpu:", "cuda:01", "cpu:00", "cuda:127",
                                    "cuda:128", "cuda:255", "cuda:2147483648", "cuda:99999999999999999999", "cpu:0"])
def test_the_device_spelling_is_checked_as_torch_reads_it_without_importing_torch(device):
    """The syntax check is a pattern (no torch import, seconds on a slow machine); it must accept exactly the strings
    torch.device reads as the cpu or cuda device they name (torch wraps an index above 127: cuda:128 is cuda:-128)."""
    import torch

    from hexdesign.sim.devices import _syntax_problem

    try:
        torch_accepts = torch.device(device).type in ("cpu", "cuda") and str(torch.device(device)) == device
    except (RuntimeError, TypeError, ValueError):
        torch_accepts = False
    assert (_syntax_problem(device) is None) == torch_accepts, device


def test_a_refused_setting_is_said_without_loading_torch_or_the_rest():
    """A typo costs the seconds of composing the config, not of loading torch, scipy and pandas (a first hour of
    refusals on a slow machine)."""
    code = ("import sys, runpy; sys.argv = ['hexdesign-evaluate', 'evaluation.seeds=0']\n"
            "try:\n    runpy.run_module('hexdesign.apps.evaluate', run_name='__main__')\nexcept SystemExit as e:\n    code = e.code\n"
            "print(code, sorted(m for m in ('torch', 'scipy', 'pandas', 'warp', 'matplotlib') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.stdout.strip() == "2 []", (r.stdout, r.stderr[-2000:])
    assert r.stderr.strip() == "error: evaluation.seeds: must be at least 1, got 0"
