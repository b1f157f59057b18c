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


def settings_sentence(study_dir: Path) -> str | None:
    """What the study measured, from the run's .hydra/ (None without it): task, encoding, evaluation protocol, PPO
    preset, stages and their budgets, as a reader of the page needs them to judge its numbers."""
    from omegaconf import OmegaConf

    run = study_dir / ".hydra"
    if not (run / "config.yaml").exists():
        return None
    try:
        cfg = OmegaConf.to_container(OmegaConf.load(run / "config.yaml"), resolve=False)
        hydra = OmegaConf.to_container(OmegaConf.load(run / "hydra.yaml"), resolve=False) if (run / "hydra.yaml").exists() else {}
    except Exception:  # noqa: BLE001 - a courtesy line: a damaged .hydra/ leaves it out
        return None
    choices = ((hydra.get("hydra") or {}).get("runtime") or {}).get("choices") or {}
    ev, opt = cfg.get("evaluation") or {}, cfg.get("optimizer") or {}
    stages = ", ".join(f"{st.get('name')} ({st.get('kind')}, {st.get('budget')} designs)" for st in opt.get("stages") or [])
    return (f"settings: task {(cfg.get('task') or {}).get('name', '?')}, encoding {(cfg.get('design') or {}).get('name', '?')}, evaluation "
            f"{ev.get('name', '?')} ({ev.get('seeds', '?')} seeds, {ev.get('epochs', '?')} epochs per halving stage, keeping "
            f"{ev.get('keep', '?')}), PPO {choices.get('ppo', '?')}, sim.device {(cfg.get('sim') or {}).get('device', '?')}; stages: {stages}; "
            f"feasible_only {str(opt.get('feasible_only', '?')).lower()}, batch size {opt.get('batch_size', '?')} (every field: "
            ".hydra/config.yaml)")


def best_design(study_dir: Path, summary: dict) -> BestDesign | None:
    """The best trial's repaired airframe from its folder (evaluations/trial-<n>/summary.json); None without one."""
    if summary.get("best_trial") is None:
        return None
    folder = study_dir / "evaluations" / f"trial-{summary['best_trial']:04d}"
    if not (folder / "summary.json").exists():
        return None
    trial = json.loads((folder / "summary.json").read_text())
    motors = trial.get("motors")
    if not motors:
        return None
    best_xi, xi = summary.get("best_xi"), trial.get("xi")
    if best_xi is not None and xi is not None and not np.allclose(np.asarray(xi, float), np.asarray(best_xi, float), rtol=0, atol=1e-9):
        return None  # the folder of another study's trial (a study run in a folder that held another): not this design
    layout = MotorLayout(np.array([m["position_m"] for m in motors], float), np.array([m["axis"] for m in motors], float),
                         np.array([m["spin"] for m in motors], float))
    figures = [folder / f for f in ("render.png", "envelope.png") if (folder / f).exists()]
    return BestDesign(pose_table(layout), describe_layout(layout), figures)
