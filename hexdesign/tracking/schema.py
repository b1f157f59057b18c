"""What one evaluated airframe records in MLflow, the same for a study's trials, its reference design,
`hexdesign-evaluate` and `hexdesign-compare`: one filter or plot in the MLflow UI covers them all.

- params: the study context (study, task, encoding, evaluation, ppo, stage) on every run; ξ one
  component per parameter (`x00`...), so the UI's scatter and parallel-coordinates views can use them;
  the repaired pose of every motor (`m1.r_m`, `m1.theta_deg`, `m1.phi_deg`, `m1.alpha_deg`,
  `m1.gamma_deg`, ...), angles in the canonical ranges of `MotorLayout.to_angles`;
- metrics: task performance and the evaluation's scalars; per-epoch curves of every seed
  (`seed3.reward`, `.crossed`, `.missed`, `.crashes`, `.lr` and the halving `.stage`, the epoch as
  step) and the kept seed's again as `curve.reward`, `curve.crossed`, `curve.missed` (one name across
  runs, for the UI's compare view);
- tags: `hexdesign.status` = feasible | infeasible | failed | interrupted | pruned, the git commit as
  MLflow's source tags.
"""

from __future__ import annotations

import functools
import json
import math
import sys
from pathlib import Path

import numpy as np

import hexdesign
from hexdesign.design.poses import MotorLayout

PARAM_LIMIT = 6000  # characters MLflow keeps of a parameter value


def design_params(xi) -> dict[str, float]:
    return {f"x{i:02d}": round(float(v), 6) for i, v in enumerate(xi)}


def pose_params(motors: list[dict]) -> dict[str, float]:
    """Per-motor (r, θ, φ, α, γ) of a layout given as `MotorLayout.to_json()`."""
    layout = MotorLayout(np.array([m["position_m"] for m in motors]), np.array([m["axis"] for m in motors]),
                         np.array([m["spin"] for m in motors], float))
    out = {}
    for k, a in enumerate(layout.to_angles(), 1):
        out.update({f"m{k}.r_m": round(a.r, 5), f"m{k}.theta_deg": round(math.degrees(a.theta), 2),
                    f"m{k}.phi_deg": round(math.degrees(a.phi), 2), f"m{k}.alpha_deg": round(math.degrees(a.alpha), 2),
                    f"m{k}.gamma_deg": round(math.degrees(a.gamma), 2)})
    return out


def status_of(outcome) -> str:
    if getattr(outcome, "interrupted", False):
        return "interrupted"
    if getattr(outcome, "pruned", False):
        return "pruned"
    if outcome.value is None:
        return "failed"
    return "feasible" if outcome.feasible else "infeasible"


SEED_CURVES = ("reward", "crossed", "missed", "crashes", "lr", "stage")  # every seed's, per logged epoch
KEPT_CURVES = ("reward", "crossed", "missed")  # the kept seed's again, under one name across runs (`curve.*`)


def curve_metrics(curves: dict, kept_seed) -> list[tuple[str, float, int]]:
    """(key, value, step) for every logged point of every seed, and the kept seed's again as `curve.*`."""
    out = []
    for seed, points in curves.items():
        kept = str(seed) == str(kept_seed)
        for pt in points:
            step = int(pt["epoch"])
            out += [(f"seed{seed}.{k}", float(pt[k]), step) for k in SEED_CURVES if _finite(pt.get(k))]
            if kept:
                out += [(f"curve.{k}", float(pt[k]), step) for k in KEPT_CURVES if _finite(pt.get(k))]
    return out


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def scalar_metrics(outcome) -> dict[str, float]:
    m = {k: float(v) for k, v in outcome.metrics.items() if isinstance(v, (int, float)) and not isinstance(v, bool)
         and math.isfinite(float(v))}
    if outcome.value is not None:
        m["task_performance"] = float(outcome.value)
    return m


def evaluation_outcome(res, built, artifacts: dict | None = None):
    """An `EvaluationResult` of a built airframe as the study's `Outcome` (Outcome.from_evaluation, plus the
    airframe's mass, envelope and poses): the same record whether a study, `hexdesign-evaluate` or
    `hexdesign-compare` evaluated it."""
    from hexdesign.design.feasibility import axis_envelope
    from hexdesign.optimize.objective import Outcome

    af = built.airframe
    env = axis_envelope(af)
    metrics = {"mass_kg": af.mass, **{f"accel_{'pos' if k[0] == '+' else 'neg'}_{k[1]}": v for k, v in env.items()}}
    params = {"motors": json.dumps(af.layout.to_json()), "translations_m": json.dumps(built.repair.translations.tolist()),
              "mass_kg": af.mass, "inertia_kgm2": json.dumps(af.inertia.tolist()), "hover_feasible": res.hover_feasible}
    return Outcome.from_evaluation(res, metrics, params, dict(artifacts or {}))


def outcome_params(outcome) -> dict[str, str]:
    """The objective's own parameters (JSON strings are kept whole up to MLflow's limit) and the poses."""
    out = {k: str(v)[:PARAM_LIMIT] for k, v in outcome.params.items() if k != "built"}
    motors = outcome.params.get("motors")
    if motors:
        out.update({k: str(v) for k, v in pose_params(json.loads(motors) if isinstance(motors, str) else motors).items()})
    return out


@functools.lru_cache(maxsize=1)
def source_tags() -> dict[str, str]:
    """MLflow's source tags: the git commit of the checkout the code runs from (a wheel: the version only), and the
    package set that ran (hexdesign.provenance: `hexdesign.software` as JSON, `hexdesign.software_id` to filter on)."""
    from hexdesign import provenance

    sw = provenance.software()
    tags = {"mlflow.source.type": "LOCAL", "mlflow.source.name": Path(sys.argv[0]).name or "hexdesign",
            "hexdesign.version": hexdesign.__version__, "hexdesign.software": json.dumps(sw, sort_keys=True),
            "hexdesign.software_id": provenance.software_id(sw)}
    if sw.get("git"):
        tags["mlflow.source.git.commit"] = sw["git"].removesuffix("+dirty")
        tags["hexdesign.git_dirty"] = str(sw["git"].endswith("+dirty")).lower()
    return tags
