"""Helpers for PPO tests: tiny simulations and synthetic rollouts."""

from __future__ import annotations

import numpy as np
import torch

from hexdesign.rl.config import PPOConfig
from hexdesign.rl.ppo import BatchedPPO, Rollout
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.simulator import Simulator


def tiny_cfg(**kw) -> PPOConfig:
    base = dict(envs_per_seed=16, horizon=4, minibatch_size=16, update_epochs=2, hidden=[8, 8])
    base.update(kw)
    return PPOConfig(**base)


def tiny_trainer(airframe, seeds, cfg: PPOConfig) -> BatchedPPO:
    sim = Simulator([airframe], np.zeros(len(seeds) * cfg.envs_per_seed, dtype=np.int64), TaskConfig(), MotorConfig(), SimConfig())
    return BatchedPPO(sim, seeds, cfg)


def synthetic_rollout(S, E, T, M, gen: torch.Generator) -> Rollout:
    r = lambda *s: torch.randn(*s, generator=gen)
    return Rollout(obs=r(S, E, T, 15), next_obs=r(S, E, T, 15), actions=r(S, E, T, M), log_prob=r(S, E, T) - 8.0,
                   mu=0.3 * r(S, E, T, M), log_std=torch.zeros(S, 1, 1, M), value=r(S, E, T), advantage=r(S, E, T),
                   returns=r(S, E, T), reward=r(S, E, T), raw_obs=r(S, E, T, 15),
                   gate_event=torch.zeros(S, E, T), terminated=torch.zeros(S, E, T, dtype=torch.bool))


def slice_rollout(ro: Rollout, s: int) -> Rollout:
    return Rollout(**{k: (None if v is None else v[s:s + 1].clone()) for k, v in ro.__dict__.items()})
