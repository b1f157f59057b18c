"""Where an epoch's GPU time goes: the kernels of a few training epochs at the paper's sizes, by total time.

CUPTI reports the kernels inside CUDA graphs one by one, so this profiles the graphed training the
evaluation runs. Prints the top kernels, the kernel count and the GPU time per epoch; the rows of a
second table group them by name family (gemm, elementwise, reduce, sort, warp step, ...).

Usage (repo root, on a GPU): PYTHONPATH=. python docs/diagnostics/profile_update.py [runs] [overrides...]
e.g. `... profile_update.py 4 ppo.fused_adam=false` (runs: seeds trained together; stage 3 of the paper has 4)
"""

import collections
import sys
import time

import numpy as np
import torch
from torch.profiler import ProfilerActivity, profile

from hexdesign.design.build import build_airframe
from hexdesign.rl.ppo import BatchedPPO
from hexdesign.sim.simulator import Simulator
from tests.conftest import compose_obj

# inductor's kernels (ppo.compile_loss): triton_tem = GEMM templates, triton_red/per = reductions, triton_poi = pointwise
FAMILIES = (("gemm", ("gemm", "sm90", "cutlass", "ampere", "cublas", "triton_tem")), ("reduce", ("triton_red", "triton_per")),
            ("elementwise", ("triton_poi",)), ("warp step", ("step_kernel",)),
            ("sort", ("sort", "radix", "Sort")), ("reduce", ("reduce", "Reduce")), ("index", ("index", "gather")),
            ("adam", ("adam", "Adam", "foreach", "Foreach")), ("elementwise", ("elementwise", "vectorized", "unrolled")))


def family(name: str) -> str:
    return next((f for f, keys in FAMILIES if any(k in name for k in keys)), "other")


def main(runs: int, overrides: list[str], epochs: int = 5) -> None:
    cfg = compose_obj("evaluate", ["design=planar", "task=task_b", "sim.device=cuda", *overrides])
    af = build_airframe(cfg.design, cfg.airframe).airframe
    sim = Simulator([af], np.zeros(runs * cfg.ppo.envs_per_seed, dtype=np.int64), cfg.task, cfg.motor, cfg.sim)
    tr = BatchedPPO(sim, list(range(runs)), cfg.ppo)
    for _ in range(3):  # eager, capture, replay
        tr.train_epoch()
    torch.cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(epochs):
        tr.train_epoch()
    torch.cuda.synchronize()
    wall = (time.perf_counter() - t0) / epochs * 1e3
    with profile(activities=[ProfilerActivity.CUDA]) as prof:
        for _ in range(epochs):
            tr.train_epoch()
        torch.cuda.synchronize()
    kernels = [e for e in prof.events() if e.device_type.name == "CUDA" and "memcpy" not in e.name.lower() and "memset" not in e.name.lower()]
    total = sum(e.time_range.elapsed_us() for e in kernels) / epochs / 1e3  # ms per epoch
    by_name = collections.defaultdict(lambda: [0, 0.0])
    for e in kernels:
        by_name[e.name][0] += 1
        by_name[e.name][1] += e.time_range.elapsed_us()
    print(f"{torch.cuda.get_device_name()}  runs={runs} envs/run={cfg.ppo.envs_per_seed} overrides={overrides}")
    print(f"kernels per epoch: {len(kernels) / epochs:.0f}   GPU kernel time per epoch: {total:.2f} ms   wall per epoch "
          f"(unprofiled): {wall:.2f} ms")
    print(f"{'calls/epoch':>11} {'ms/epoch':>9} {'us/call':>8}  kernel")
    for name, (n, t) in sorted(by_name.items(), key=lambda kv: -kv[1][1])[:30]:
        print(f"{n / epochs:11.0f} {t / epochs / 1e3:9.3f} {t / n:8.1f}  {name[:110]}")
    fam = collections.defaultdict(lambda: [0, 0.0])
    for name, (n, t) in by_name.items():
        fam[family(name)][0] += n
        fam[family(name)][1] += t
    print(f"\n{'family':<12} {'calls/epoch':>11} {'ms/epoch':>9}")
    for f, (n, t) in sorted(fam.items(), key=lambda kv: -kv[1][1]):
        print(f"{f:<12} {n / epochs:11.0f} {t / epochs / 1e3:9.3f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 4, sys.argv[2:])
