"""The real objective: decode, repair and build each design of a batch, then train them all together
(one simulation, each design with its own seeds and sequential halving) and measure them."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hexdesign.design.airframe import AirframeConstants
from hexdesign.design.build import build_airframe
from hexdesign.design.encoding import DesignEncoding
from hexdesign.design.feasibility import axis_envelope, is_hover_feasible
from hexdesign.evaluation.halving import AirframeEvaluator
from hexdesign.files import machine_refused_write, save_torch, write_json
from hexdesign.optimize.objective import Outcome, guarded
from hexdesign.tracking.schema import evaluation_outcome


@dataclass
class AirframeObjective:
    encoding: DesignEncoding
    constants: AirframeConstants
    evaluator: AirframeEvaluator
    artifacts_dir: Path
    repair_seed: int = 0
    render: bool = True
    # where each batch keeps its halving checkpoint until its outcomes are recorded: a retried slot's batch (the
    # same designs in the same order) continues from its last stage boundary (hexdesign.evaluation.checkpoint)
    checkpoint_dir: Path | None = None

    @property
    def dim(self) -> int:
        return self.encoding.dim

    def __post_init__(self):
        self._built: dict[tuple, object] = {}  # the designs checked for hover, to be evaluated next (built once)

    def _build(self, xi):
        key = tuple(map(float, xi))
        if key in self._built:
            return self._built.pop(key)
        return build_airframe(self.encoding.with_xi(list(key)), self.constants, self.repair_seed)

    def feasible_design(self, xi) -> bool:
        """Hover after repair (the LP, milliseconds after the repair): optimizer.feasible_only's check.
        A design that passes is kept built for its evaluation."""
        built = self._build(xi)
        ok = is_hover_feasible(built.airframe)
        if ok:
            self._built = dict(list(self._built.items())[-63:])  # a bounded cache: a claimed batch at most
            self._built[tuple(map(float, xi))] = built
        return ok

    def _record(self, xi, built, res, name: str | None = None) -> Outcome:
        from hexdesign.viz.airframe import plot_envelopes, render_airframe

        af = built.airframe
        out = self.artifacts_dir / (name or f"eval-{abs(hash(tuple(np.round(xi, 9)))) % 10**10:010d}")
        out.mkdir(parents=True, exist_ok=True)
        env = axis_envelope(af)
        summary = {**res.to_dict(), "xi": list(map(float, xi)), "motors": af.layout.to_json(), "mass_kg": af.mass,
                   "com_m": af.com.tolist(), "inertia_kgm2": af.inertia.tolist(), "repair": built.repair.to_json(),
                   "accel_envelope_mps2": env}
        artifacts = {}
        if self.render:
            artifacts["render"] = render_airframe(af, self.constants.cage_size_m, self.constants.propeller_radius_m, out / "render.png")
            artifacts["envelope"] = plot_envelopes({"design": af}, out / "envelope.png", 36)
        if res.policy is not None:
            artifacts["policy"] = save_torch(res.policy, out / "policy.pt")
        # last: a summary.json says the folder is whole (a write refused before it stops the study; guarded)
        artifacts = {"summary": write_json(out / "summary.json", summary), **artifacts}
        return evaluation_outcome(res, built, artifacts)

    def _record_one(self, xi, built, res, name, rung) -> Outcome:
        """Record a design of the batch; one whose batch failed is evaluated alone (its rung reports still apply)."""
        if res is None:
            stop = None if rung is None else (lambda _, epochs, score: rung(epochs, score))
            res = self.evaluator.evaluate_many([built.airframe], stop=stop)[0]
        return self._record(xi, built, res, name)

    def rung_steps(self) -> list[int]:
        """Epochs each run has trained at the protocol's halving boundaries (where a pruner may stop a design)."""
        return [int(v) for v in np.cumsum(self.evaluator.protocol.epochs)[:-1]]

    def final_step(self) -> int:
        return int(sum(self.evaluator.protocol.epochs))

    def evaluate(self, xs: list, names: list[str] | None = None, rungs: list | None = None, on_saved=None) -> list[Outcome]:
        """names: a folder name per design (the study passes `trial-<number>`); without, a hash of xi.
        rungs: per design, report(epochs, score) -> True to stop it at a halving boundary.
        on_saved(stages_done): called each time the batch's checkpoint is written (the study's progress on an interrupted slot)."""
        names = list(names) if names is not None else [None] * len(xs)
        built = [guarded(lambda x: Outcome(0.0, params={"built": self._build(x)}), x) for x in xs]
        ok = [i for i, b in enumerate(built) if b.value is not None]
        ckpt = None if self.checkpoint_dir is None or not ok else Path(self.checkpoint_dir) / f"batch-{batch_key([xs[i] for i in ok])}.pt"
        stop = None if rungs is None else (lambda jj, epochs, score: rungs[ok[jj]](epochs, score))
        try:
            results = self.evaluator.evaluate_many([built[i].params["built"].airframe for i in ok], stop=stop,
                                                   **({"checkpoint": ckpt, "on_saved": on_saved} if ckpt else {}))
        except Exception as e:  # noqa: BLE001 - the batch failed together: evaluate one by one to isolate the culprit
            if machine_refused_write(e):  # a checkpoint the machine refused: no design's fault (guarded); the kept one stays for the retry
                raise
            results = [None] * len(ok)
        outcomes = list(built)
        for i, res in zip(ok, results):
            outcomes[i] = guarded(lambda x, i=i, res=res: self._record_one(x, built[i].params["built"], res, names[i],
                                                                       None if rungs is None else rungs[i]), xs[i])
        if ckpt is not None:
            ckpt.unlink(missing_ok=True)  # recorded: the study makes the outcomes durable from here
        return outcomes


    def discard_checkpoints(self) -> None:
        """Remove the batches' checkpoints left behind (a batch given up after its last interruption): the study ended."""
        if self.checkpoint_dir is not None:
            for f in Path(self.checkpoint_dir).glob("batch-*.pt"):
                f.unlink(missing_ok=True)


def batch_key(xs: list) -> str:
    """A name for a batch of designs (in order), the same for a retry of it."""
    return hashlib.sha256(json.dumps([[float(v) for v in x] for x in xs]).encode()).hexdigest()[:20]
