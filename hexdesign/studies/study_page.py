"""What a design study's report shows beyond its summary line: its cost, its best evaluations, its best design."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hexdesign.design.describe import describe_layout
from hexdesign.design.poses import MotorLayout
from hexdesign.studies.poses import pose_table

LEADERS = 10  # rows of the best-evaluations table


def leaders(history: pd.DataFrame, n: int = LEADERS) -> pd.DataFrame:
    """The n best evaluations of a study's history.csv: designs that can hover and were trained to the end first (a
    pruned design's value is its rung's, an infeasible one's an untrained 0: neither is a result), each by value."""
    if history.empty:
        return history
    h = history.copy()
    h["result"] = h["feasible"].astype(bool) & ~h["pruned"].astype(bool)
    h = h.sort_values(["result", "task_performance"], ascending=[False, False], kind="stable").head(n)
    h["note"] = np.where(~h["feasible"].astype(bool), "cannot hover", np.where(h["pruned"].astype(bool), "stopped at a boundary", ""))
    cols = [c for c in ("trial", "stage", "sampler", "task_performance", "run_epochs", "note") if c in h]
    return h[cols].reset_index(drop=True)


def cost_sentence(summary: dict) -> str:
    """`3 runs; 1,317 s on cpu; 2,700 run-epochs trained`: what the study has cost over all its runs, or ''."""
    cost = summary.get("cost")
    if not cost:
        return ""
    wall = "; ".join(f"{s:,.0f} s on {d}" for d, s in cost.get("wall_s_by_device", {}).items())
    return f"cost: {cost['runs']} run(s){'; ' + wall if wall else ''}; {cost.get('gpu_epochs', 0):,} run-epochs trained"


@dataclass
class BestDesign:
    poses: pd.DataFrame  # one row per motor: r, phi, theta, alpha, gamma, spin (studies/poses.py)
    directions: str  # where its motors push, in words (design/describe.py)
    figures: list[Path]  # its render and acceleration envelope, when its trial folder has them


def _run_config(study_dir: Path) -> tuple[dict, dict] | None:
    """The run's .hydra/config.yaml and hydra.yaml as plain data (None without them, or damaged)."""
    from omegaconf import OmegaConf

    run = study_dir / ".hydra"
    if not (run / "config.yaml").exists():
        return None
    try:
        cfg = OmegaConf.to_container(OmegaConf.load(run / "config.yaml"), resolve=False)
        hydra = OmegaConf.to_container(OmegaConf.load(run / "hydra.yaml"), resolve=False) if (run / "hydra.yaml").exists() else {}
    except Exception:  # noqa: BLE001 - a courtesy line: a damaged .hydra/ leaves it out
        return None
    return (cfg, hydra) if isinstance(cfg, dict) else None


def _recorded(study_dir: Path, summary: dict | None, key: str, group: str, field: str) -> str | None:
    """summary.json's `key` (recorded since 2026-12-25), else the run's .hydra/config.yaml's `group.field`, else None."""
    if summary and summary.get(key):
        return str(summary[key])
    run = _run_config(study_dir)
    value = ((run[0].get(group) or {}) if run else {}).get(field)
    return str(value) if value else None


def study_objective(study_dir: Path, summary: dict | None = None) -> str | None:
    """The study's objective kind."""
    return _recorded(study_dir, summary, "objective", "objective", "kind")


def study_encoding(study_dir: Path, summary: dict | None = None) -> str | None:
    """The study's design encoding."""
    return _recorded(study_dir, summary, "encoding", "design", "name")


def settings_sentence(study_dir: Path, summary: dict | None = None) -> str | None:
    """What the study measured, from the run's .hydra/ (None without it): its objective, and for one that trains its
    designs the task, encoding, evaluation protocol and PPO preset; stages and their budgets, as a reader of the page
    needs them to judge its numbers. A stand-in objective (analytic, fidelity) is said to be one: it has no task,
    protocol or PPO preset, whatever the config's groups hold."""
    from hexdesign.optimize.objectives import STAND_INS

    run = _run_config(study_dir)
    if run is None:
        return None
    cfg, hydra = run
    choices = ((hydra.get("hydra") or {}).get("runtime") or {}).get("choices") or {}
    ev, opt = cfg.get("evaluation") or {}, cfg.get("optimizer") or {}
    kind = study_objective(study_dir, summary) or "airframe"  # a run from before objectives had kinds trained its designs
    stages = ", ".join(f"{st.get('name')} ({st.get('kind')}, {st.get('budget')} designs)" for st in opt.get("stages") or [])
    encoding = (cfg.get("design") or {}).get("name", "?")
    tail = (f"stages: {stages}; feasible_only {str(opt.get('feasible_only', '?')).lower()}, batch size {opt.get('batch_size', '?')} "
            "(every field: .hydra/config.yaml)")
    if kind in STAND_INS:
        o = cfg.get("objective") or {}
        read = (f"; read after {o.get('epochs', '?')} stand-in epochs with {o.get('seeds', '?')} stand-in seeds"
                if kind == "fidelity" else "")
        infeasible = f"; 'cannot hover' here means xi[0] below {o['infeasible_below']}" if "infeasible_below" in o else ""
        return (f"settings: objective {kind} ({STAND_INS[kind]}{read}, so no task, evaluation protocol or PPO preset{infeasible}), "
                f"encoding {encoding}; {tail}")
    what = " (each design trained and measured)" if kind == "airframe" else ""
    return (f"settings: objective {kind}{what}, task {(cfg.get('task') or {}).get('name', '?')}, encoding {encoding}, evaluation "
            f"{ev.get('name', '?')} ({ev.get('seeds', '?')} seeds, {ev.get('epochs', '?')} epochs per halving stage, keeping "
            f"{ev.get('keep', '?')}), PPO {choices.get('ppo', '?')}, sim.device {(cfg.get('sim') or {}).get('device', '?')}; {tail}")


def _inspect_hint(encoding: str | None, xi) -> str:
    if not encoding or xi is None:
        return ""
    return f"; to see it as an airframe: hexdesign-inspect design={encoding} design.xi=[{','.join(f'{v:.6g}' for v in xi)}]"


def best_design(study_dir: Path, summary: dict) -> BestDesign | str | None:
    """The best trial's repaired airframe from its folder (evaluations/trial-<n>/summary.json); None without a best
    trial; where it has one but the page cannot show its airframe, the sentence that says why (a stand-in objective
    builds none; its folder is another worker's, another study's, or holds no motors) and how to see it."""
    from hexdesign.optimize.objectives import STAND_INS

    if summary.get("best_trial") is None:
        return None
    best_xi = summary.get("best_xi")
    hint = _inspect_hint(study_encoding(study_dir, summary), best_xi)
    kind = study_objective(study_dir, summary)
    if kind in STAND_INS:
        return (f"no poses, render or envelope: objective {kind} builds no airframe (a formula of xi scored each design, "
                f"nothing was trained){hint}")
    name = f"evaluations/trial-{summary['best_trial']:04d}"
    folder = study_dir / name
    if not (folder / "summary.json").exists():
        return (f"no poses, render or envelope: its folder {name}/ is not in this run folder (a study run by several "
                f"workers keeps each trial's files in the run folder of the worker that evaluated it){hint}")
    trial = json.loads((folder / "summary.json").read_text())
    motors = trial.get("motors")
    if not motors:
        return f"no poses, render or envelope: {name}/summary.json records no motors{hint}"
    xi = trial.get("xi")
    if best_xi is not None and xi is not None and not np.allclose(np.asarray(xi, float), np.asarray(best_xi, float), rtol=0, atol=1e-9):
        # the folder of another study's trial (a study run in a folder that held another): not this design
        return f"no poses, render or envelope: {name}/ in this run folder holds another study's design (its xi differs){hint}"
    layout = MotorLayout(np.array([m["position_m"] for m in motors], float), np.array([m["axis"] for m in motors], float),
                         np.array([m["spin"] for m in motors], float))
    figures = [folder / f for f in ("render.png", "envelope.png") if (folder / f).exists()]
    return BestDesign(pose_table(layout), describe_layout(layout), figures)
