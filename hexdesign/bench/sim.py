"""Simulation throughput: the fused warp step against the same step in plain torch eager ops, and against the
step kernel compiled the other way (specialised to the options' paths, or generic with every path in)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import torch

from hexdesign.sim import reference
from hexdesign.sim.simulator import Simulator


# Bytes one env-step must move on the common path (no gate event, no reset), M motors:
# reads design_id 4, actions 4M, state pos/quat/vel/omega 52, speeds 4M, gate+gate_prev 24,
# d_best/steps/crossed/missed 16; writes pos/quat/vel/omega 52, speeds 4M, d_best and steps 8, obs 60,
# reward 4, gate_event 4, terminated + truncated 2 (gates and counters are stored only at a gate event
# or a reset). Per-design parameters are cached and not counted.
def bytes_per_env_step(n_motors: int) -> int:
    reads = 4 + 4 * n_motors + 52 + 4 * n_motors + 24 + 16
    writes = 52 + 4 * n_motors + 8 + 60 + 4 + 4 + 2
    return reads + writes


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def time_warp(sim: Simulator, steps: int) -> float:
    sim.actions.uniform_(-1, 1)
    for _ in range(3):  # compile, capture the graph, warm up
        sim.step()
    _sync(sim.device)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    _sync(sim.device)
    return sim.num_envs * steps / (time.perf_counter() - t0)


def time_torch_eager(sim: Simulator, steps: int) -> float:
    """The array reference over float32 torch tensors on the same device, same airframes."""
    dev = sim.device
    state = {k: v.clone() for k, v in sim.state_record().items() if k != "rng_state"}
    state["design_id"] = sim.design_id.long()
    params = dict(sim.params)
    actions = torch.rand(sim.num_envs, sim.num_motors, device=dev) * 2 - 1
    rand = lambda *shape: torch.rand(*shape, device=dev)
    for _ in range(2):
        state, _ = reference.step(state, params, actions, sim.task, sim.motor, sim.cfg, 0.5, rand)
    _sync(dev)
    t0 = time.perf_counter()
    for _ in range(steps):
        state, _ = reference.step(state, params, actions, sim.task, sim.motor, sim.cfg, 0.5, rand)
    _sync(dev)
    return sim.num_envs * steps / (time.perf_counter() - t0)


def bench_sim(airframes, sizes, steps, device, task, motor, sim_cfg, eager_max_n, seed=0, progress=None) -> list[dict]:
    rows = []
    for n in sizes:
        design_id = np.arange(n) % len(airframes)
        sim_cfg.device = device
        sim = Simulator(airframes, design_id, task, motor, sim_cfg, seed=seed)
        warp_rate = time_warp(sim, steps)
        eager_rate = time_torch_eager(sim, max(steps // 4, 5)) if n <= eager_max_n else None
        # the same step with every optional path compiled in (sim.specialize_kernel=false), same run
        generic = Simulator(airframes, design_id, task, motor, dataclasses.replace(sim_cfg, specialize_kernel=not sim_cfg.specialize_kernel),
                            seed=seed)
        other_rate = time_warp(generic, steps)
        del generic
        b = bytes_per_env_step(sim.num_motors)
        rows.append({
            "n": n, "device": str(sim.device), "steps_per_s": warp_rate, "torch_eager_steps_per_s": eager_rate,
            "speedup_vs_eager": None if eager_rate is None else warp_rate / eager_rate,
            "bytes_per_env_step": b, "effective_GB_per_s": warp_rate * b / 1e9,
            "specialized": sim_cfg.specialize_kernel, "other_kernel_steps_per_s": other_rate,  # specialised <-> generic
        })
        if progress:
            progress(rows[-1])
        del sim
        if device.startswith("cuda"):
            torch.cuda.empty_cache()
    return rows
