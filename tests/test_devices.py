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
