"""The real objective: decode, repair and build each design of a batch, then train them all together
(one simulation, each design with its own seeds and sequential halving) and measure them."""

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

    def _build(self, xi):
        return build_airframe(MirroredEncoding(self.encoding.name, self.encoding.pairs, list(map(float, xi))), self.constants, self.repair_seed)

    def _record(self, xi, built, res, name: str | None = None) -> Outcome:
        from hexdesign.viz.airframe import plot_envelopes, render_airframe

        af = built.airframe
        out = self.artifacts_dir / (name or f"eval-{abs(hash(tuple(np.round(xi, 9)))) % 10**10:010d}")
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
        kept = next((s["seed"] for s in res.seeds if s.get("kept")), None)
        params = {"motors": json.dumps(af.layout.to_json()), "translations_m": json.dumps(built.repair.translations.tolist()),
                  "mass_kg": af.mass, "inertia_kgm2": json.dumps(af.inertia.tolist()), "hover_feasible": res.hover_feasible,
                  **({"kept_seed": kept} if kept is not None else {})}
        return Outcome(res.task_performance, res.hover_feasible, metrics, params, artifacts, curves=res.curves)

    def evaluate(self, xs: list, names: list[str] | None = None) -> list[Outcome]:
        """names: a folder name per design (the study passes `trial-<number>`); without, a hash of xi."""
        names = list(names) if names is not None else [None] * len(xs)
        built = [guarded(lambda x: Outcome(0.0, params={"built": self._build(x)}), x) for x in xs]
        ok = [i for i, b in enumerate(built) if b.value is not None]
        try:
            results = self.evaluator.evaluate_many([built[i].params["built"].airframe for i in ok])
        except Exception:  # noqa: BLE001 - the batch failed together: evaluate one by one to isolate the culprit
            results = [None] * len(ok)
        outcomes = list(built)
        for i, res in zip(ok, results):
            b = built[i].params["built"]
            outcomes[i] = guarded(lambda x: self._record(
                x, b, res if res is not None else self.evaluator.evaluate(b.airframe), names[i]), xs[i])  # noqa: B023  (called at once)
        return outcomes
