"""CPU threads for torch, chosen so a CPU run neither idles cores nor collapses beside a neighbour.

torch's default intra-op thread count is the machine's core count, which ignores the CPU affinity
(`taskset`, Slurm's `--cpus-per-task`) and the cgroup CPU quota (containers, `docker --cpus`); with more
threads than usable cores, OpenMP's barriers wait on descheduled threads and small-tensor training
slows by an order of magnitude. And the networks here are small (64-64-64 MLPs over a few thousand
environments): on a quiet 2-core machine one thread ran the smoke evaluation in 7.9 s, two threads in
7.1 s (libgomp spinning) or 13.5 s (passive wait), and beside one busy process one thread took 9.5 s,
two spinning threads 25.9 s (BENCHMARKS.md, "CPU threads"). So `sim.cpu_threads: 0` (auto) is one
thread per process (scale out with processes: study workers, Slurm jobs); a positive value is taken as
given, capped at the usable cores (affinity, then cgroup quota), with a log line when capped. Warp's
CPU kernels run serially in the calling thread (warp compiles each launch into a plain loop), so warp
and torch never run at the same time and torch's threads are the only pool to size.

The choice is deterministic for a given machine and settings (never load-dependent), so CPU runs
stay bitwise reproducible where they ran before.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import logging
import math
import os
import sys
from pathlib import Path

from hexdesign.errors import ConfigError

CGROUP_ROOT = Path("/sys/fs/cgroup")
log = logging.getLogger(__name__)


def _own_cgroup_v2_dir(root: Path, proc_cgroup: Path) -> Path | None:
    """The process's cgroup v2 directory (the '0::<path>' line of /proc/self/cgroup)."""
    try:
        for line in proc_cgroup.read_text().splitlines():
            if line.startswith("0::"):
                return root / line[3:].lstrip("/")
    except OSError:
        pass
    return None


def cgroup_cpu_limit(root: Path = CGROUP_ROOT, proc_cgroup: Path = Path("/proc/self/cgroup")) -> float | None:
    """CPUs allowed by the cgroup quota (cgroup v2 `cpu.max`, or v1 `cpu.cfs_quota_us`), None when unlimited.

    The tightest quota from the process's cgroup up to the root counts (a parent's limit applies too)."""
    limits = []
    own = _own_cgroup_v2_dir(root, proc_cgroup)
    dirs = []
    if own is not None:
        d = own
        while True:
            dirs.append(d)
            if d == root or root not in d.parents:
                break
            d = d.parent
    if root not in dirs:
        dirs.append(root)
    for d in dirs:  # cgroup v2
        try:
            quota, period = (d / "cpu.max").read_text().split()[:2]
        except (OSError, ValueError):
            continue
        if quota != "max" and float(period) > 0:
            limits.append(float(quota) / float(period))
    for d in (root / "cpu", root / "cpu,cpuacct"):  # cgroup v1
        try:
            quota = float((d / "cpu.cfs_quota_us").read_text())
            period = float((d / "cpu.cfs_period_us").read_text())
        except (OSError, ValueError):
            continue
        if quota > 0 and period > 0:
            limits.append(quota / period)
    return min(limits) if limits else None


def usable_cpus(affinity: set | None = None, quota: float | None = None) -> int:
    """Cores this process may run on: the affinity mask, capped by the cgroup quota (at least 1)."""
    if affinity is None:
        affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else set(range(os.cpu_count() or 1))
    n = len(affinity)
    if quota is not None:
        n = min(n, max(1, math.floor(quota)))
    return max(1, n)


AUTO_THREADS = 1  # what sim.cpu_threads=0 gives (the module docstring says why)


def choose_threads(requested: int, usable: int | None = None) -> int:
    """requested 0: AUTO_THREADS; requested > 0: that many, at most the usable cores."""
    if requested < 0:
        raise ConfigError("sim.cpu_threads", f"must be 0 (auto: one thread per process) or a positive count, got {requested}")
    usable = usable if usable is not None else usable_cpus(quota=cgroup_cpu_limit())
    if requested == 0:
        return min(AUTO_THREADS, usable)
    if requested > usable:
        log.info("sim.cpu_threads=%d capped at the %d cores this process may use (affinity, cgroup quota)", requested, usable)
    return min(requested, usable)


def apply_cpu_threads(requested: int) -> int:
    """Set torch's intra-op threads (at an app's start, before any work); returns the count in use. Where torch is not
    loaded yet it is set the moment torch is (a run on the analytic objective, a refused study, never loads it: a
    couple of seconds per process saved on a slow machine)."""
    n = choose_threads(requested)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(n)  # also sizes MKL's and OpenMP's pools
    else:
        for hook in [h for h in sys.meta_path if isinstance(h, _ThreadsOnTorchImport)]:
            sys.meta_path.remove(hook)  # the latest setting wins
        sys.meta_path.insert(0, _ThreadsOnTorchImport(n))
    return n


class _ThreadsOnTorchImport(importlib.abc.MetaPathFinder):
    """An import hook that finds torch as the other finders do and sets its threads once its module has run; it
    leaves sys.meta_path then, not when asked for torch's spec (a library's bare `importlib.util.find_spec("torch")`,
    to test whether torch is installed, would otherwise use it up and the later import run at torch's default)."""

    def __init__(self, threads: int):
        self.threads = threads

    def find_spec(self, name, path=None, target=None):
        if name != "torch":
            return None
        spec = next((s for f in list(sys.meta_path) if f is not self and hasattr(f, "find_spec")
                     for s in [f.find_spec(name, path, target)] if s is not None), None)
        if spec is None or spec.loader is None:
            return spec
        run_module, hook = spec.loader.exec_module, self

        def run_then_set_threads(module):
            run_module(module)
            if hook in sys.meta_path:
                sys.meta_path.remove(hook)
            module.set_num_threads(hook.threads)

        spec.loader.exec_module = run_then_set_threads  # this spec's own loader object (each find_spec makes a new one)
        return spec
