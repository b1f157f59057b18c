"""The real objective: decode, repair, build, train with sequential halving, measure (one design at a time)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from hexdesign.design.airframe import AirframeConstants
from hexdesign.design.build import build_airframe
from hexdesign.design.encoding import MirroredEncoding
from hexdesign.design.feasibility import axis_envelope
from hexdesign.evaluation.halving import AirframeEvaluator
from hexdesign.optimize.objective import Outcome, guarded


@dataclass
class AirframeObjective:
    encoding: MirroredEncoding
    constants: AirframeConstants
    evaluator: AirframeEvaluator
    artifacts_dir: Path
    repair_seed: int = 0
    render: bool = True

    @property
    def dim(self) -> int:
        return self.encoding.dim

    def _one(self, xi) -> Outcome:
        from hexdesign.viz.airframe import plot_envelopes, render_airframe

        built = build_airframe(MirroredEncoding(self.encoding.name, self.encoding.pairs, list(map(float, xi))), self.constants, self.repair_seed)
        af = built.airframe
        res = self.evaluator.evaluate(af)
        out = self.artifacts_dir / f"eval-{abs(hash(tuple(np.round(xi, 9)))) % 10**10:010d}"
        out.mkdir(parents=True, exist_ok=True)
        env = axis_envelope(af)
        summary = {**res.summary(), "xi": list(map(float, xi)), "motors": af.layout.to_json(), "mass_kg": af.mass,
                   "com_m": af.com.tolist(), "inertia_kgm2": af.inertia.tolist(), "repair": built.repair.to_json(),
                   "accel_envelope_mps2": env}
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        artifacts = {"summary": out / "summary.json"}
        if self.render:
            artifacts["render"] = render_airframe(af, self.constants.cage_size_m, self.constants.propeller_radius_m, out / "render.png")
            artifacts["envelope"] = plot_envelopes({"design": af}, out / "envelope.png", 36)
        if res.policy is not None:
            torch.save(res.policy, out / "policy.pt")
            artifacts["policy"] = out / "policy.pt"
        metrics = {"gates_crossed_mean": res.gates_crossed_mean, "gates_missed_mean": res.gates_missed_mean,
                   "crash_rate": res.crash_rate, "wall_time_s": res.wall_time_s, "mass_kg": af.mass, "env_steps": res.env_steps,
                   **{f"accel_{'pos' if k[0] == '+' else 'neg'}_{k[1]}": v for k, v in env.items()}}
        for s in res.seeds:
            for i, v in enumerate(s["task_performance"]):
                metrics[f"seed{s['seed']}_stage{i}"] = v
        params = {"motors": json.dumps(af.layout.to_json()), "translations_m": json.dumps(built.repair.translations.tolist()),
                  "mass_kg": af.mass, "inertia_kgm2": json.dumps(af.inertia.tolist()), "hover_feasible": res.hover_feasible}
        return Outcome(res.task_performance, res.hover_feasible, metrics, params, artifacts)

    def evaluate(self, xs: list) -> list[Outcome]:
        return [guarded(self._one, x) for x in xs]
