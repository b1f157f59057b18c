"""Closed-loop evaluation of an airframe: train several seeds with sequential halving, keep the best
policy, and measure its task performance. This is the objective of the design optimization."""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import torch

from hexdesign import interrupts
from hexdesign.design.airframe import Airframe
from hexdesign.design.feasibility import is_hover_feasible
from hexdesign.errors import NonFiniteError
from hexdesign.evaluation import checkpoint as checkpoints
from hexdesign.evaluation.checkpoint import fingerprint
from hexdesign.evaluation.config import EvaluationConfig
from hexdesign.evaluation.performance import EpisodeStats, deterministic_policy, record_trajectory, run_episodes
from hexdesign.rl.config import PPOConfig
from hexdesign.rl.ppo import BatchedPPO
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.simulator import Simulator

log = logging.getLogger(__name__)

# logged every log_every epochs (and at each stage's end) as means over the epochs since the last point: one epoch's 16-step rollout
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
    """What one evaluation of an airframe found: the record behind `hexdesign-evaluate`'s summary.json, a study
    trial's summary.json and its Outcome (`Outcome.from_evaluation`), and so its MLflow run."""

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
    pruned: bool = False  # stopped at a halving boundary by `stop` (task_performance: its best run's ranking score there)
    run_epochs: int = 0  # epochs summed over the design's runs (GPU-epochs)

    def to_dict(self) -> dict:
        """The record as JSON-ready data (summary.json); the policy and the curves have files of their own."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("policy", "curves")}

    @classmethod
    def from_dict(cls, d: dict) -> EvaluationResult:
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})

    def metrics(self) -> dict:
        """Its scalars by name (the study's Outcome.metrics, MLflow's metrics): gates, crashes, time, env-steps and
        every seed's task performance at every halving stage (`seed3_stage1`)."""
        m = {"gates_crossed_mean": self.gates_crossed_mean, "gates_missed_mean": self.gates_missed_mean, "crash_rate": self.crash_rate,
             "wall_time_s": self.wall_time_s, "env_steps": self.env_steps, "run_epochs": self.run_epochs}
        for s in self.seeds:
            for i, v in enumerate(s["task_performance"]):
                m[f"seed{s['seed']}_stage{i}"] = v
        return m

    @property
    def kept_seed(self) -> int | None:
        return next((s["seed"] for s in self.seeds if s.get("kept")), None)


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

    def trajectory(self, af: Airframe, model, seed: int) -> dict:
        """One episode of `af` (nominal) flown by the deterministic policy of a one-run model, recorded for plots."""
        return record_trajectory(self._sim([af], 1, seed=seed, training=False), deterministic_policy(model, self.ppo.obs_clip))

    def evaluate(self, af: Airframe, progress=None, checkpoint: Path | None = None) -> EvaluationResult:
        return self.evaluate_many([af], progress, checkpoint=checkpoint)[0]

    def _stage_sim(self, airframes: list, run_design: list[int], stage: int) -> Simulator:
        """The training simulation of a halving stage: its own seed, so a resumed stage starts as the original did."""
        return self._sim([airframes[j] for j in run_design], self.ppo.envs_per_seed, self.protocol.first_seed + 100 * stage, training=True)

    def evaluate_many(self, airframes: list[Airframe], progress=None, seed_offsets: list[int] | None = None,
                      checkpoint: Path | None = None, stop=None, on_saved=None) -> list[EvaluationResult]:
        """Sequential halving for several airframes at once: all their runs train in one simulation,
        and each airframe keeps its own best runs at every stage. seed_offsets[j] shifts airframe j's
        seeds (repeated trainings of one design are entries with different offsets).

        checkpoint: a file written at every stage boundary (hexdesign.evaluation.checkpoint); when it holds
        this evaluation's last boundary, the evaluation continues from there (bitwise the same result on the CPU).
        stop(j, epochs, score) -> True ends airframe j at a boundary before the last stage (multi-fidelity
        across designs): asked for each airframe still training, in order, with its best run's score. Resumed from a
        checkpoint, the boundaries passed before it are told to stop again, in the same order and with the same
        scores, their answers ignored (the decisions taken stand): the caller, whose records of the interrupted
        attempt may be gone (a study retries under a new trial), sees every boundary once per attempt.
        on_saved(stages_done) is called after each checkpoint is written (halving stages done): work a kill from then on
        no longer loses."""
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
        timings = {"training": 0.0, "rollout": 0.0, "update": 0.0, "ranking": 0.0, "final": 0.0}
        n_stages = len(p.epochs)
        fp = fingerprint(self.task, self.motor, self.sim_cfg, cfg, p, airframes, offsets)
        saved = checkpoints.load(checkpoint, fp)
        if saved is None:
            first_stage, survivors = 0, []
            trainer = BatchedPPO(self._stage_sim(airframes, run_design, 0), run_seed, cfg)
        else:
            for j, stopped in saved.get("stopped", []):  # designs a pruner stopped at an earlier boundary
                results[j] = EvaluationResult(**stopped)
                feasible.remove(j)
            if stop is not None:
                replay_boundaries(stop, p.epochs, saved, results)
            if not feasible:
                return results
            first_stage, run_design, run_seed, survivors = saved["next_stage"], saved["run_design"], saved["run_seed"], saved["survivors"]
            records = {(j, s): r for j, s, r in saved["records"]}
            curves = {(j, s): c for j, s, c in saved["curves"]}
            env_steps, timings = dict(saved["env_steps"]), dict(saved["timings"])
            t_start -= saved["elapsed_s"]
            sim = self._stage_sim(airframes, run_design, first_stage) if first_stage < n_stages else None
            trainer = BatchedPPO.from_state(saved["trainer"], sim, cfg) if sim is not None else None
            if sim is None:  # killed after the last stage: only the final measurement is left
                model = BatchedPPO.model_from_state(saved["trainer"], airframes[feasible[0]].n_motors, cfg).to(self.sim_cfg.device)
                best_model = model.select(torch.as_tensor(survivors, device=model.log_std.device))
            log.info("resuming the evaluation from %s: %s, epoch %d", checkpoint, f"stage {first_stage + 1} of {n_stages}"
                     if first_stage < n_stages else "only the final measurement left", saved["trainer"]["epoch"])
        for stage in range(first_stage, n_stages):
            epochs, keep = p.epochs[stage], p.keep[stage]
            t0 = time.perf_counter()
            window, n_window = 0.0, 0  # curve fields summed since the last logged point (on the device)
            sums = torch.zeros(len(LOSS_FIELDS) + len(STATE_FIELDS), trainer.S, device=trainer.device)
            for i in range(epochs):
                interrupts.check()  # a Ctrl-C whose KeyboardInterrupt was swallowed (hexdesign.interrupts)
                stats = trainer.train_epoch()
                sums += torch.stack([stats[k] for k in (*LOSS_FIELDS, *STATE_FIELDS)])
                for j in run_design:
                    env_steps[j] += trainer.E * cfg.horizon
                window, n_window = window + torch.stack([stats[k] for k in CURVE_FIELDS], 1), n_window + 1
                # one device-to-host copy for every run and field; a stage's last epochs are a point too (shorter
                # than log_every: a run shorter than log_every still has its curve)
                if trainer.epoch % p.log_every == 0 or i == epochs - 1:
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
            ranked = self.measure_runs([airframes[j] for j in run_design], trainer.model, p.ranking_episodes, seed=10_000 + stage)
            scores = ranked.task_performance.tolist()
            for r, key in enumerate(zip(run_design, run_seed)):
                records[key]["task_performance"].append(scores[r])
            survivors = []
            for j in list(feasible):  # each airframe keeps its own best runs
                mine = [r for r, d in enumerate(run_design) if d == j]
                if stop is not None and stage < len(p.epochs) - 1 and stop(j, trainer.epoch, max(scores[r] for r in mine)):
                    feasible.remove(j)
                    results[j] = EvaluationResult(task_performance=max(scores[r] for r in mine), hover_feasible=True, pruned=True,
                                                  seeds=[v for (d, _), v in records.items() if d == j], env_steps=env_steps[j],
                                                  wall_time_s=time.perf_counter() - t_start,
                                                  curves={str(k[1]): v for k, v in curves.items() if k[0] == j},
                                                  run_epochs=sum(v["epochs"] for (d, _), v in records.items() if d == j))
                    continue
                survivors += [mine[i] for i in halving_survivors([scores[r] for r in mine], keep)]
            timings["ranking"] += time.perf_counter() - t0
            log.info("halving stage %d of %d, epoch %d: seeds %s scored %s; %d kept per airframe", stage + 1, n_stages,
                     trainer.epoch, run_seed, [round(x, 2) for x in scores], keep)
            if not feasible:  # every airframe stopped
                if checkpoint is not None:
                    checkpoints.save(checkpoint, {"fingerprint": fp, "next_stage": n_stages, "stopped": stopped_state(results)})
                    if on_saved:
                        on_saved(n_stages)
                return results
            if stage < n_stages - 1:
                run_design, run_seed = [run_design[r] for r in survivors], [run_seed[r] for r in survivors]
                trainer = trainer.select(survivors, self._stage_sim(airframes, run_design, stage + 1))
            else:
                best_model = trainer.model.select(torch.as_tensor(survivors, device=trainer.device))
            if checkpoint is not None:
                checkpoints.save(checkpoint, {
                    "fingerprint": fp, "next_stage": stage + 1, "run_design": run_design, "run_seed": run_seed, "survivors": survivors,
                    "records": [[j, s, r] for (j, s), r in records.items()], "curves": [[j, s, c] for (j, s), c in curves.items()],
                    "env_steps": env_steps, "timings": timings, "elapsed_s": time.perf_counter() - t_start, "trainer": trainer.state_dict(),
                    "stopped": stopped_state(results)})
                if on_saved:
                    on_saved(stage + 1)
        best_runs = survivors  # one per airframe after the last stage (keep[-1] == 1), in design order
        device = best_model.log_std.device
        t0 = time.perf_counter()
        final = self.measure_runs([airframes[run_design[r]] for r in best_runs], best_model, p.final_episodes, seed=99_999)
        timings["final"] = time.perf_counter() - t0
        wall = time.perf_counter() - t_start
        for i, r in enumerate(best_runs):
            j, s = run_design[r], run_seed[r]
            records[(j, s)]["kept"] = True
            one = best_model.select(torch.as_tensor([i], device=device))
            results[j] = EvaluationResult(
                task_performance=float(final.task_performance[i]), gates_crossed_mean=float(final.gates_crossed[i]),
                gates_missed_mean=float(final.gates_missed[i]), crash_rate=float(final.crash_rate[i]), hover_feasible=True,
                seeds=[v for (d, _), v in records.items() if d == j], env_steps=env_steps[j], wall_time_s=wall,
                timings_s=dict(timings), curves={str(k[1]): v for k, v in curves.items() if k[0] == j},
                policy=policy_state(one, s, self.ppo.obs_clip, trained_on(airframes[j], self.task, self.sim_cfg)),
                run_epochs=sum(v["epochs"] for (d, _), v in records.items() if d == j),
            )
        return results


def replay_boundaries(stop, epochs: list[int], saved: dict, results: list) -> None:
    """Tell `stop` the boundaries a checkpoint's evaluation passed (before the last stage), boundary by boundary and
    design by design as they were first asked, each with the design's best run's score there; answers ignored."""
    seeds: dict[int, list] = {}
    for j, _, record in saved.get("records", []):
        seeds.setdefault(j, []).append(record)
    for j, r in enumerate(results):  # a pruned design's records travel with its result
        if r is not None and r.pruned:
            seeds[j] = r.seeds
    steps = np.cumsum(epochs)[:-1]
    for b in range(min(int(saved["next_stage"]), len(steps))):
        for j in sorted(seeds):
            scores = [rec["task_performance"][b] for rec in seeds[j] if len(rec["task_performance"]) > b]
            if scores:
                stop(j, int(steps[b]), max(scores))


def stopped_state(results: list) -> list:
    """The designs a pruner stopped, as [index, fields] for a checkpoint (plain values: torch.load(weights_only=True))."""
    return [[j, dataclasses.asdict(r)] for j, r in enumerate(results) if r is not None and r.pruned]


def trained_on(airframe, task, sim) -> dict:
    """What a kept policy was trained for, saved with it: play warns when flown on another design or task, export
    writes its speed range and rate (plain values: torch.load(weights_only=True) reads them)."""
    return {"design": airframe.name, "task": task.name, "n_motors": int(airframe.n_motors), "dt_s": float(sim.dt_s),
            "speed_min_rps": float(airframe.speed_min_rps), "speed_max_rps": float(airframe.speed_max_rps)}


def policy_state(model, seed: int, obs_clip: float = 5.0, trained_for: dict | None = None) -> dict:
    """Weights and normalizer statistics of a one-run model as plain tensors (torch.load(weights_only=True)), and
    `trained_for` (trained_on's) as `trained_on` when given."""
    # clone: a parameter may be a view into a larger buffer (FlatParameters), which torch.save would store whole
    return {"seed": seed, "obs_clip": obs_clip, **({"trained_on": trained_for} if trained_for else {}),
            **{k: v.detach()[0].cpu().clone() for k, v in model.state_dict().items()}}
