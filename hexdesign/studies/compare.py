"""Comparisons of airframes (paper §IV): repeated trainings per design and task, cross-task
evaluation of the trained policies, and their sensitivity to scaled task parameters."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import pandas as pd

from hexdesign.design.airframe import Airframe
from hexdesign.evaluation.halving import AirframeEvaluator
from hexdesign.rl.networks import ActorCritic
from hexdesign.sim.config import TaskConfig
from hexdesign.studies.compare_config import AIRFRAME_FIELDS, BATCHINGS, SensitivityConfig


def scaled_task(task: TaskConfig, name: str, scale: float) -> TaskConfig:
    v = getattr(task, name)
    return replace(task, **{name: [x * scale for x in v] if isinstance(v, (list, tuple)) else v * scale})


def scaled_airframe(af: Airframe, name: str, scale: float) -> Airframe:
    if name not in AIRFRAME_FIELDS:
        raise ValueError(f"airframe field {name!r} is not one of {AIRFRAME_FIELDS}")
    return replace(af, **{name: getattr(af, name) * scale})


@dataclass
class Trained:
    design: str
    variant: str
    train_task: str
    repeat: int
    airframe: Airframe
    policy: dict | None
    result: object


def train_all(designs: dict, tasks: dict, variants: dict, make_evaluator, repeats: int, progress=None,
              checkpoint_dir: Path | None = None, batching: str = "together") -> list[Trained]:
    """Every design x variant x training task, `repeats` times. batching: `together` trains every design's repeats
    in one batch per (variant, task); `per_design` one batch per design, so that each halving stage of a large
    comparison fits a bounded job, and each design gets the result it gets compared alone (the simulator's random
    streams follow a run's place in its batch: the two batchings draw alike, not the same numbers).
    checkpoint_dir: each batch keeps its halving checkpoint there (`<variant>-<task>.pt`, per design
    `<variant>-<task>-<design>.pt`), so a comparison run again after a kill continues every batch from its last
    stage boundary (hexdesign.evaluation.checkpoint)."""
    if batching not in BATCHINGS:
        raise ValueError(f"batching must be one of {BATCHINGS}, got {batching!r}")
    out = []
    names = list(designs)
    groups = [names] if batching == "together" else [[n] for n in names]
    for vname in variants:
        for tname, task in tasks.items():
            ev = make_evaluator(task, variants[vname], vname)
            for group in groups:
                afs = [designs[n] for n in group for _ in range(repeats)]
                offsets = [1000 * r for _ in group for r in range(repeats)]
                stem = f"{vname}-{tname}" + ("" if batching == "together" else f"-{group[0]}")
                resume = {} if checkpoint_dir is None else {"checkpoint": Path(checkpoint_dir) / f"{stem}.pt"}
                results = ev.evaluate_many(afs, progress, seed_offsets=offsets, **resume)
                for k, res in enumerate(results):
                    n, r = group[k // repeats], k % repeats
                    out.append(Trained(n, vname, tname, r, designs[n], res.policy, res))
    return out


def _rows(trained: list[Trained], stats, eval_task: str, fld: str | None, scale: float) -> list[dict]:
    if stats is None:
        return []
    return [{"design": t.design, "variant": t.variant, "train_task": t.train_task, "eval_task": eval_task, "field": fld or "",
             "scale": scale, "repeat": t.repeat, "task_performance": float(stats.task_performance[i]),
             "gates_crossed": float(stats.gates_crossed[i]), "gates_missed": float(stats.gates_missed[i]),
             "crash_rate": float(stats.crash_rate[i])} for i, t in enumerate(trained)]


def evaluate_policies(trained: list[Trained], task: TaskConfig, make_evaluator, episodes: int, seed: int):
    """Task performance of trained (airframe, policy) pairs on another task (infeasible ones: 0)."""
    ok = [t for t in trained if t.policy is not None]
    if not ok:
        return [], None
    ev: AirframeEvaluator = make_evaluator(task, None)
    stats = ev.measure_runs([t.airframe for t in ok], ActorCritic.from_states([t.policy for t in ok]).to(ev.sim_cfg.device), episodes, seed)
    return ok, stats


def compare_table(trained: list[Trained], tasks: dict, make_evaluator, episodes: int, cross_task: bool,
                  sensitivity: SensitivityConfig) -> pd.DataFrame:
    rows = []
    for t in trained:  # the training task: the measurement sequential halving already made
        r = t.result
        rows.append({"design": t.design, "variant": t.variant, "train_task": t.train_task, "eval_task": t.train_task, "field": "",
                     "scale": 1.0, "repeat": t.repeat, "task_performance": r.task_performance, "gates_crossed": r.gates_crossed_mean,
                     "gates_missed": r.gates_missed_mean, "crash_rate": r.crash_rate})
    groups = {}
    for t in trained:
        groups.setdefault((t.variant, t.train_task), []).append(t)
    for (_variant, train_task), group in groups.items():
        if cross_task:
            for eval_name, task in tasks.items():
                if eval_name != train_task:
                    ok, st = evaluate_policies(group, task, make_evaluator, episodes, seed=7)
                    rows += _rows(ok, st, eval_name, None, 1.0)
        if sensitivity.enabled and train_task == sensitivity.task:
            for fld in sensitivity.fields:
                for scale in sensitivity.scales:
                    if scale == 1.0:
                        continue
                    ok, st = evaluate_policies(group, scaled_task(tasks[train_task], fld, scale), make_evaluator, episodes, seed=11)
                    rows += _rows(ok, st, train_task, fld, scale)
            for fld in sensitivity.airframe_fields:
                for scale in sensitivity.scales:
                    if scale == 1.0:
                        continue
                    scaled = [replace(t, airframe=scaled_airframe(t.airframe, fld, scale)) for t in group]
                    ok, st = evaluate_policies(scaled, tasks[train_task], make_evaluator, episodes, seed=11)
                    rows += _rows(ok, st, train_task, f"airframe.{fld}", scale)
    return pd.DataFrame(rows)
