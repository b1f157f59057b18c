"""Training throughput: env-steps per second of batched PPO (rollout + update) for several run counts,
with the time split between rollout and update."""

from __future__ import annotations

import time

import numpy as np
import torch

from hexdesign.rl.ppo import BatchedPPO
from hexdesign.sim.simulator import Simulator


def _sync(device):
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def bench_train(airframe, runs_list, epochs, task, motor, sim_cfg, ppo, progress=None) -> list[dict]:
    rows = []
    for runs in runs_list:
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
        steps = runs * ppo.envs_per_seed * ppo.horizon * epochs
        rows.append({
            "runs": runs, "envs_per_run": ppo.envs_per_seed, "device": str(sim.device),
            "env_steps_per_s": steps / (t_roll + t_upd), "rollout_s_per_epoch": t_roll / epochs,
            "update_s_per_epoch": t_upd / epochs, "rollout_only_env_steps_per_s": steps / t_roll,
        })
        if progress:
            progress(rows[-1])
        del tr, sim
    return rows
