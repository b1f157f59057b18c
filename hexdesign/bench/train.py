"""Training throughput: env-steps per second of batched PPO (rollout + update) for several run counts,
with the time split between rollout and update."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import torch

from hexdesign.rl.ppo import BatchedPPO
from hexdesign.sim.simulator import Simulator


def _sync(device):
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _time_epochs(airframe, runs, epochs, task, motor, sim_cfg, ppo) -> tuple[float, float, str]:
    """Seconds of rollout and of update over `epochs` epochs (after two warm-up epochs that capture the graphs)."""
    sim = Simulator([airframe], np.zeros(runs * ppo.envs_per_seed, dtype=np.int64), task, motor, sim_cfg)
    tr = BatchedPPO(sim, list(range(runs)), ppo)
    for _ in range(2):
        tr.train_epoch()
    t_roll = t_upd = 0.0
    for _ in range(epochs):
        _sync(sim.device)
        t0 = time.perf_counter()
        ro = tr.rollout()
        _sync(sim.device)
        t1 = time.perf_counter()
        tr.update(ro)
        tr.epoch += 1
        _sync(sim.device)
        t_roll += t1 - t0
        t_upd += time.perf_counter() - t1
    return t_roll, t_upd, str(sim.device)


def bench_train(airframe, runs_list, epochs, task, motor, sim_cfg, ppo, progress=None, reference: bool = True) -> list[dict]:
    """On CUDA each row also times the same training without CUDA graphs (the same-run reference), unless
    reference is off (comparing variants of the graphed path with each other: half the time)."""
    rows = []
    for runs in runs_list:
        t_roll, t_upd, device = _time_epochs(airframe, runs, epochs, task, motor, sim_cfg, ppo)
        steps = runs * ppo.envs_per_seed * ppo.horizon * epochs
        row = {
            "runs": runs, "envs_per_run": ppo.envs_per_seed, "device": device,
            "env_steps_per_s": steps / (t_roll + t_upd), "rollout_s_per_epoch": t_roll / epochs,
            "update_s_per_epoch": t_upd / epochs, "rollout_only_env_steps_per_s": steps / t_roll,
            "no_graphs_env_steps_per_s": None, "speedup_vs_no_graphs": None,
        }
        if reference and device.startswith("cuda") and (ppo.cuda_graph or ppo.rollout_cuda_graph):
            eager = dataclasses.replace(ppo, cuda_graph=False, rollout_cuda_graph=False)
            r_roll, r_upd, _ = _time_epochs(airframe, runs, epochs, task, motor, sim_cfg, eager)
            row["no_graphs_env_steps_per_s"] = steps / (r_roll + r_upd)
            row["speedup_vs_no_graphs"] = (r_roll + r_upd) / (t_roll + t_upd)
        rows.append(row)
        if progress:
            progress(row)
    return rows
