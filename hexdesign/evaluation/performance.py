"""Task performance (paper §III-D): mean over episodes of crossed - 10 x missed within one episode,
with the deterministic (mean) action. Each environment runs exactly one episode."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from hexdesign.rl.networks import ActorCritic
from hexdesign.sim.simulator import OBS_DIM, Simulator


@dataclass
class EpisodeStats:
    """Per run (S,) tensors."""

    task_performance: torch.Tensor
    gates_crossed: torch.Tensor
    gates_missed: torch.Tensor
    crash_rate: torch.Tensor
    episodes: int


@torch.no_grad()
def run_episodes(sim: Simulator, runs: int, act, curriculum: float = 1.0) -> EpisodeStats:
    """Run every environment of `sim` (runs x episodes, run-major) through its first episode.

    `act(obs (S, K, 15)) -> actions (S, K, M)`; None flies untrained with zero actions.
    """
    n = sim.num_envs
    k = n // runs
    sim.set_curriculum(curriculum)
    finished = torch.zeros(n, dtype=torch.bool, device=sim.device)
    crossed = torch.zeros(n, device=sim.device)
    missed = torch.zeros(n, device=sim.device)
    crashed = torch.zeros(n, dtype=torch.bool, device=sim.device)
    for _ in range(sim.episode_steps):
        a = act(sim.obs.reshape(runs, k, OBS_DIM))
        sim.step(a.reshape(n, -1))
        new = sim.done & ~finished
        crossed = torch.where(new, sim.ep_crossed, crossed)
        missed = torch.where(new, sim.ep_missed, missed)
        crashed |= new & sim.terminated.bool()
        finished |= new
    perf = (crossed - 10.0 * missed).reshape(runs, k)
    return EpisodeStats(perf.mean(1), crossed.reshape(runs, k).mean(1), missed.reshape(runs, k).mean(1),
                        crashed.reshape(runs, k).float().mean(1), k)


def deterministic_policy(model: ActorCritic, obs_clip: float):
    return lambda obs: model.actor(model.normalized_obs(obs, obs_clip))


@torch.no_grad()
def record_trajectory(sim: Simulator, act, env: int = 0, curriculum: float = 1.0) -> dict:
    """Positions and gates of one environment's first episode (for trajectory plots)."""
    sim.set_curriculum(curriculum)
    runs = 1
    pos, gates = [sim.pos[env].cpu().numpy().copy()], [sim.gate[env].cpu().numpy().copy()]
    events = []
    for _ in range(sim.episode_steps):
        sim.step(act(sim.obs.reshape(runs, -1, OBS_DIM)).reshape(sim.num_envs, -1))
        if bool(sim.done[env]):
            events.append(float(sim.gate_event[env]))
            break
        pos.append(sim.pos[env].cpu().numpy().copy())
        gates.append(sim.gate[env].cpu().numpy().copy())
        events.append(float(sim.gate_event[env]))
    return {"pos": np.array(pos), "gates": np.array(gates), "events": np.array(events)}
