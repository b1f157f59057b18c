"""CPU threads from the affinity and the cgroup quota; the wait policy set before torch loads OpenMP."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hexdesign.errors import ConfigError
from hexdesign.threads import apply_cpu_threads, cgroup_cpu_limit, choose_threads, usable_cpus

ROOT = Path(__file__).resolve().parents[1]


def fake_cgroup(tmp_path, v2: dict | None = None, v1: tuple | None = None, own: str = "job"):
    root = tmp_path / "cg"
    (root / own).mkdir(parents=True)
    proc = tmp_path / "proc_cgroup"
    proc.write_text(f"1:cpu:/\n0::/{own}\n")
    for rel, text in (v2 or {}).items():
        (root / rel).mkdir(parents=True, exist_ok=True)
        (root / rel / "cpu.max").write_text(text)
    if v1:
        (root / "cpu").mkdir(exist_ok=True)
        (root / "cpu" / "cpu.cfs_quota_us").write_text(str(v1[0]))
        (root / "cpu" / "cpu.cfs_period_us").write_text(str(v1[1]))
    return root, proc


def test_cgroup_v2_quota_of_the_process_and_its_parents(tmp_path):
    root, proc = fake_cgroup(tmp_path, {"job": "150000 100000\n"})
    assert cgroup_cpu_limit(root, proc) == 1.5
    root, proc = fake_cgroup(tmp_path / "b", {"job": "max 100000\n", "": "300000 100000\n"})
    assert cgroup_cpu_limit(root, proc) == 3.0  # the parent's limit applies
    root, proc = fake_cgroup(tmp_path / "c", {"job": "max 100000\n"})
    assert cgroup_cpu_limit(root, proc) is None


def test_cgroup_v1_quota_and_no_quota(tmp_path):
    root, proc = fake_cgroup(tmp_path, v1=(200000, 100000))
    assert cgroup_cpu_limit(root, proc) == 2.0
    root, proc = fake_cgroup(tmp_path / "b", v1=(-1, 100000))
    assert cgroup_cpu_limit(root, proc) is None
    assert cgroup_cpu_limit(tmp_path / "missing", tmp_path / "missing_proc") is None


def test_usable_cpus_is_the_affinity_capped_by_the_quota():
    assert usable_cpus({0, 1, 2, 3}, None) == 4
    assert usable_cpus({0, 1, 2, 3}, 2.5) == 2
    assert usable_cpus({0, 1}, 8.0) == 2
    assert usable_cpus({0, 1, 2, 3}, 0.5) == 1  # a fractional quota still runs one thread
    assert usable_cpus() == len(os.sched_getaffinity(0)) or cgroup_cpu_limit() is not None


def test_choose_threads_auto_explicit_and_refused():
    assert choose_threads(0, usable=3) == 1 and choose_threads(2, usable=3) == 2
    assert choose_threads(5, usable=3) == 3  # never more threads than usable cores: barriers would wait on descheduled ones
    with pytest.raises(ConfigError, match="sim.cpu_threads"):
        choose_threads(-1)


def test_an_app_start_sets_torchs_threads_from_the_affinity():
    """In a process pinned to one core (taskset), even an explicit 4 gives torch one thread."""
    code = ("import os, torch; os.sched_setaffinity(0, {min(os.sched_getaffinity(0))}); "
            "from hexdesign.threads import apply_cpu_threads; n = apply_cpu_threads(4); "
            "print(n, torch.get_num_threads(), os.environ['OMP_WAIT_POLICY'])")
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    env["PYTHONPATH"] = f"{ROOT}{os.pathsep}{ROOT / 'plugins'}"
    out = subprocess.run([sys.executable, "-c", code.replace("import os, torch;", "import os, hexdesign, torch;")],
                         capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "1", "PASSIVE"]


def test_the_users_wait_policy_is_kept():
    env = {**os.environ, "OMP_WAIT_POLICY": "ACTIVE", "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", "import hexdesign, os; print(os.environ['OMP_WAIT_POLICY'])"],
                         capture_output=True, text=True, env=env, timeout=60)
    assert out.stdout.strip() == "ACTIVE"


def test_apply_sets_torch(monkeypatch):
    import torch

    before = torch.get_num_threads()
    try:
        assert apply_cpu_threads(1) == 1 and torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def fresh_python(code: str) -> list[str]:
    """What `code` prints in a new interpreter without the OpenMP/MKL thread variables (torch not loaded yet)."""
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")} | {"PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


def test_threads_chosen_before_torch_loads_are_set_when_it_does():
    """An app sets the threads at its start; a run that never needs torch (the analytic objective) never loads it, and
    one that loads it later gets the chosen count as if set at the start."""
    code = ("import os, sys; from hexdesign.threads import apply_cpu_threads; apply_cpu_threads(2); apply_cpu_threads(1); "
            "before = 'torch' in sys.modules; import torch; print(before, torch.get_num_threads(), "
            "sum(type(h).__name__ == '_ThreadsOnTorchImport' for h in sys.meta_path))")
    assert fresh_python(code) == ["False", "1", "0"]  # not loaded by the choice; the latest choice; the hook gone after use


def test_a_bare_find_spec_of_torch_does_not_use_the_choice_up():
    """Libraries test whether torch is installed with `importlib.util.find_spec("torch")`; the hook left sys.meta_path
    on that call, and the import that followed ran at torch's default (one thread per core)."""
    code = ("import importlib.util, sys; from hexdesign.threads import apply_cpu_threads; apply_cpu_threads(1); "
            "assert importlib.util.find_spec('torch') is not None and 'torch' not in sys.modules; importlib.util.find_spec('torch'); "
            "import torch; print(torch.get_num_threads(), sum(type(h).__name__ == '_ThreadsOnTorchImport' for h in sys.meta_path))")
    assert fresh_python(code) == ["1", "0"]
