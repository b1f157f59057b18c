"""Closed-loop evaluation of an airframe: train several seeds with sequential halving, keep the best
policy, and measure its task performance. This is the objective of the design optimization."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from hexdesign.design.airframe import Airframe
from hexdesign.design.feasibility import is_hover_feasible
from hexdesign.errors import NonFiniteError
from hexdesign.evaluation.config import EvaluationConfig
from hexdesign.evaluation.performance import EpisodeStats, deterministic_policy, run_episodes
from hexdesign.rl.config import PPOConfig
from hexdesign.rl.ppo import BatchedPPO
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.simulator import Simulator

log = logging.getLogger(__name__)

# logged every log_every epochs as means over the epochs since the last point: one epoch's 16-step rollout
# alone aliases with the episodes, which stay in phase across environments once nothing crashes
CURVE_FIELDS = ("reward", "crossed", "missed", "crashes", "gate_distance")
# summed over each stage's epochs (a NaN or infinity survives the sum) and checked once at the stage's end
LOSS_FIELDS = ("policy_loss", "value_loss", "kl")
STATE_FIELDS = ("reward", "gate_distance")


def check_finite(trainer: BatchedPPO, sums: torch.Tensor, run_seed: list[int]) -> None:
    """Raise NonFiniteError naming the first run whose losses, flown states or weights went non-finite.
    sums: (len(LOSS_FIELDS) + len(STATE_FIELDS), S) per-run sums over the stage's epochs."""
    bad = {"losses": ~torch.isfinite(sums[: len(LOSS_FIELDS)]).all(0), "states": ~torch.isfinite(sums[len(LOSS_FIELDS):]).all(0),
           "weights": trainer.nonfinite_runs()}
    flags = torch.stack(list(bad.values())).cpu()  # one device-to-host copy per stage
    for what, row in zip(bad, flags):
        if row.any():
            run = int(row.nonzero()[0, 0])
            raise NonFiniteError(f"training diverged: non-finite {what} in the run of seed {run_seed[run]} by epoch {trainer.epoch}")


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
    timings_s: dict = field(default_factory=dict)  # training (of which rollout and update), ranking, final
    curves: dict = field(default_factory=dict)  # seed -> list of {epoch, lr, *CURVE_FIELDS}
    policy: dict | None = None  # state of the kept policy (weights, normalizers)

    def summary(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in ("policy", "curves")}


class AirframeEvaluator:
    """Trains and measures one airframe on one task. All settings are plain dataclasses."""

    def __init__(self, task: TaskConfig, motor: MotorConfig, sim: SimConfig, ppo: PPOConfig, protocol: EvaluationConfig):
        protocol.validate()
        ppo.validate()
        self.task, self.motor, self.sim_cfg, self.ppo, self.protocol = task, motor, sim, ppo, protocol

    def _sim(self, run_airframes: list, envs: int, seed: int, training: bool) -> Simulator:
        """A simulation with `envs` environments per run, each run on its own airframe. Only training
        applies sim.randomization: ranking and final measurements fly the nominal airframe."""
        designs = list({id(a): a for a in run_airframes}.values())
        index = {id(a): i for i, a in enumerate(designs)}
        design_id = np.repeat([index[id(a)] for a in run_airframes], envs)
        return Simulator(designs, design_id, self.task, self.motor, self.sim_cfg, seed=seed, domain_randomization=training)

    def measure_runs(self, run_airframes: list, model, episodes: int, seed: int) -> EpisodeStats:
        """Task performance of every run (model None: untrained zero actions) on its airframe."""
        sim = self._sim(run_airframes, episodes, seed, training=False)
        m = run_airframes[0].n_motors
        act = (lambda o: torch.zeros(*o.shape[:2], m, device=o.device)) if model is None else deterministic_policy(model, self.ppo.obs_clip)
        return run_episodes(sim, len(run_airframes), act)

    def measure(self, af: Airframe, model, runs: int, episodes: int, seed: int) -> EpisodeStats:
        return self.measure_runs([af] * runs, model, episodes, seed)

    def evaluate(self, af: Airframe, progress=None) -> EvaluationResult:
        return self.evaluate_many([af], progress)[0]

    def evaluate_many(self, airframes: list[Airframe], progress=None, seed_offsets: list[int] | None = None) -> list[EvaluationResult]:
        """Sequential halving for several airframes at once: all their runs train in one simulation,
        and each airframe keeps its own best runs at every stage. seed_offsets[j] shifts airframe j's
        seeds (repeated trainings of one design are entries with different offsets)."""
        t_start = time.perf_counter()
        results: list[EvaluationResult | None] = [None] * len(airframes)
        feasible = []
        for j, af in enumerate(airframes):
            if is_hover_feasible(af):
                feasible.append(j)
            else:
                results[j] = EvaluationResult(task_performance=0.0, hover_feasible=False)
        if not feasible:
            return results
        p, cfg = self.protocol, self.ppo
        offsets = seed_offsets or [0] * len(airframes)
        run_design = [j for j in feasible for _ in range(p.seeds)]  # design-major runs
        run_seed = [p.first_seed + offsets[j] + i for j in feasible for i in range(p.seeds)]
        records = {(j, s): {"seed": s, "epochs": 0, "task_performance": [], "kept": False} for j, s in zip(run_design, run_seed)}
        curves = {(j, s): [] for j, s in records}
        env_steps = {j: 0 for j in feasible}
        trainer = BatchedPPO(self._sim([airframes[j] for j in run_design], cfg.envs_per_seed, p.first_seed, training=True), run_seed, cfg)
        timings = {"training": 0.0, "rollout": 0.0, "update": 0.0, "ranking": 0.0, "final": 0.0}
        for stage, (epochs, keep) in enumerate(zip(p.epochs, p.keep)):
            t0 = time.perf_counter()
            window, n_window = 0.0, 0  # curve fields summed since the last logged point (on the device)
            sums = torch.zeros(len(LOSS_FIELDS) + len(STATE_FIELDS), trainer.S, device=trainer.device)
            for _ in range(epochs):
                stats = trainer.train_epoch()
                sums += torch.stack([stats[k] for k in (*LOSS_FIELDS, *STATE_FIELDS)])
                for j in run_design:
                    env_steps[j] += trainer.E * cfg.horizon
                window, n_window = window + torch.stack([stats[k] for k in CURVE_FIELDS], 1), n_window + 1
                if trainer.epoch % p.log_every == 0:  # one device-to-host copy for every run and field
                    logged = torch.cat([trainer.lr[:, None], window / n_window], 1).tolist()
                    window, n_window = 0.0, 0
                    for key, row in zip(zip(run_design, run_seed), logged):
                        curves[key].append({"epoch": trainer.epoch, "stage": stage, **dict(zip(("lr", *CURVE_FIELDS), row))})
                if progress:
                    progress(trainer, stats)
            check_finite(trainer, sums, run_seed)
            for key in zip(run_design, run_seed):
                records[key]["epochs"] = trainer.epoch
            timings["training"] += time.perf_counter() - t0
            for phase, seconds in trainer.timer.collect().items():
                timings[phase] += seconds
            t0 = time.perf_counter()
            scores = self.measure_runs([airframes[j] for j in run_design], trainer.model, p.ranking_episodes,
                                       seed=10_000 + stage).task_performance.tolist()
            for r, key in enumerate(zip(run_design, run_seed)):
                records[key]["task_performance"].append(scores[r])
            survivors = []
            for j in feasible:  # each airframe keeps its own best runs
                mine = [r for r, d in enumerate(run_design) if d == j]
                survivors += [mine[i] for i in halving_survivors([scores[r] for r in mine], keep)]
            timings["ranking"] += time.perf_counter() - t0
            log.info("halving stage %d of %d, epoch %d: seeds %s scored %s; %d kept per airframe", stage + 1, len(p.epochs),
                     trainer.epoch, run_seed, [round(x, 2) for x in scores], keep)
            if stage < len(p.epochs) - 1:
                run_design, run_seed = [run_design[r] for r in survivors], [run_seed[r] for r in survivors]
                next_sim = self._sim([airframes[j] for j in run_design], cfg.envs_per_seed, p.first_seed + 100 * (stage + 1), training=True)
                trainer = trainer.select(survivors, next_sim)
        best_runs = survivors  # one per airframe after the last stage (keep[-1] == 1), in design order
        t0 = time.perf_counter()
        best_model = trainer.model.select(torch.as_tensor(best_runs, device=trainer.device))
        final = self.measure_runs([airframes[run_design[r]] for r in best_runs], best_model, p.final_episodes, seed=99_999)
        timings["final"] = time.perf_counter() - t0
        wall = time.perf_counter() - t_start
        for i, r in enumerate(best_runs):
            j, s = run_design[r], run_seed[r]
            records[(j, s)]["kept"] = True
            one = best_model.select(torch.as_tensor([i], device=trainer.device))
            results[j] = EvaluationResult(
                task_performance=float(final.task_performance[i]), gates_crossed_mean=float(final.gates_crossed[i]),
                gates_missed_mean=float(final.gates_missed[i]), crash_rate=float(final.crash_rate[i]), hover_feasible=True,
                seeds=[v for (d, _), v in records.items() if d == j], env_steps=env_steps[j], wall_time_s=wall,
                timings_s=dict(timings), curves={str(k[1]): v for k, v in curves.items() if k[0] == j},
                policy=policy_state(one, s, self.ppo.obs_clip),
            )
        return results


def policy_state(model, seed: int, obs_clip: float = 5.0) -> dict:
    """Weights and normalizer statistics of a one-run model as plain tensors (torch.load(weights_only=True))."""
    # clone: a parameter may be a view into a larger buffer (FlatParameters), which torch.save would store whole
    return {"seed": seed, "obs_clip": obs_clip, **{k: v.detach()[0].cpu().clone() for k, v in model.state_dict().items()}}
