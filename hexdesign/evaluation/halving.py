"""Closed-loop evaluation of an airframe: train several seeds with sequential halving, keep the best
policy, and measure its task performance. This is the objective of the design optimization."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from hexdesign.design.airframe import Airframe
from hexdesign.design.feasibility import is_hover_feasible
from hexdesign.evaluation.config import EvaluationConfig
from hexdesign.evaluation.performance import EpisodeStats, deterministic_policy, run_episodes
from hexdesign.rl.config import PPOConfig
from hexdesign.rl.ppo import BatchedPPO
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.simulator import Simulator


def halving_survivors(scores: list[float], keep: int) -> list[int]:
    """Indices of the `keep` best scores, best first (ties: the lower index wins)."""
    order = sorted(range(len(scores)), key=lambda i: (-scores[i], i))
    return order[:keep]


@dataclass
class EvaluationResult:
    task_performance: float
    gates_crossed_mean: float = 0.0
    gates_missed_mean: float = 0.0
    crash_rate: float = 0.0
    hover_feasible: bool = True
    seeds: list = field(default_factory=list)  # per seed: seed, epochs, task_performance per stage, kept
    env_steps: int = 0
    wall_time_s: float = 0.0
    timings_s: dict = field(default_factory=dict)  # rollout+update (training), ranking, final
    curves: dict = field(default_factory=dict)  # seed -> list of (epoch, mean reward, lr)
    policy: dict | None = None  # state of the kept policy (weights, normalizers)

    def summary(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in ("policy", "curves")}


class AirframeEvaluator:
    """Trains and measures one airframe on one task. All settings are plain dataclasses."""

    def __init__(self, task: TaskConfig, motor: MotorConfig, sim: SimConfig, ppo: PPOConfig, protocol: EvaluationConfig):
        protocol.validate()
        ppo.validate()
        self.task, self.motor, self.sim_cfg, self.ppo, self.protocol = task, motor, sim, ppo, protocol

    def _sim(self, af: Airframe, runs: int, envs: int, seed: int) -> Simulator:
        return Simulator([af], np.zeros(runs * envs, dtype=np.int64), self.task, self.motor, self.sim_cfg, seed=seed)

    def measure(self, af: Airframe, model, runs: int, episodes: int, seed: int) -> EpisodeStats:
        sim = self._sim(af, runs, episodes, seed)
        act = (lambda o: torch.zeros(*o.shape[:2], af.n_motors, device=o.device)) if model is None else deterministic_policy(model, self.ppo.obs_clip)
        return run_episodes(sim, runs, act)

    def evaluate(self, af: Airframe, progress=None) -> EvaluationResult:
        t_start = time.perf_counter()
        if not is_hover_feasible(af):
            return EvaluationResult(task_performance=0.0, hover_feasible=False, wall_time_s=time.perf_counter() - t_start)
        p, cfg = self.protocol, self.ppo
        seeds = [p.first_seed + i for i in range(p.seeds)]
        records = {s: {"seed": s, "epochs": 0, "task_performance": [], "kept": False} for s in seeds}
        curves = {s: [] for s in seeds}
        trainer = BatchedPPO(self._sim(af, len(seeds), cfg.envs_per_seed, p.first_seed), seeds, cfg)
        env_steps, timings = 0, {"training": 0.0, "ranking": 0.0, "final": 0.0}
        for stage, (epochs, keep) in enumerate(zip(p.epochs, p.keep)):
            t0 = time.perf_counter()
            for _ in range(epochs):
                stats = trainer.train_epoch()
                env_steps += trainer.S * trainer.E * cfg.horizon
                if trainer.epoch % p.log_every == 0:
                    for r, s in enumerate(trainer.seeds):
                        curves[s].append((trainer.epoch, float(stats["reward"][r]), float(trainer.lr[r])))
                if progress:
                    progress(trainer, stats)
            for s in trainer.seeds:
                records[s]["epochs"] = trainer.epoch
            timings["training"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            st = self.measure(af, trainer.model, trainer.S, p.ranking_episodes, seed=10_000 + stage)
            scores = st.task_performance.tolist()
            survivors = halving_survivors(scores, keep)
            for r, s in enumerate(trainer.seeds):
                records[s]["task_performance"].append(scores[r])
            timings["ranking"] += time.perf_counter() - t0
            if stage < len(p.epochs) - 1:
                trainer = trainer.select(survivors, self._sim(af, keep, cfg.envs_per_seed, p.first_seed + 100 * (stage + 1)))
                survivors = list(range(keep))
        trainer_best = survivors[0]
        best_seed = trainer.seeds[trainer_best]
        records[best_seed]["kept"] = True
        t0 = time.perf_counter()
        best_model = trainer.model.select(torch.as_tensor([trainer_best], device=trainer.device))
        final = self.measure(af, best_model, 1, p.final_episodes, seed=99_999)
        timings["final"] = time.perf_counter() - t0
        return EvaluationResult(
            task_performance=float(final.task_performance[0]), gates_crossed_mean=float(final.gates_crossed[0]),
            gates_missed_mean=float(final.gates_missed[0]), crash_rate=float(final.crash_rate[0]), hover_feasible=True,
            seeds=list(records.values()), env_steps=env_steps, wall_time_s=time.perf_counter() - t_start, timings_s=timings,
            curves={str(k): v for k, v in curves.items()}, policy=policy_state(best_model, best_seed, self.ppo.obs_clip),
        )


def policy_state(model, seed: int, obs_clip: float = 5.0) -> dict:
    """Weights and normalizer statistics of a one-run model as plain tensors (torch.load(weights_only=True))."""
    return {"seed": seed, "obs_clip": obs_clip, **{k: v.detach().cpu()[0] for k, v in model.state_dict().items()}}
