"""A hook that parks a worker at a named phase of an evaluation, so a test can `kill -9` it there.

Inactive unless HEXDESIGN_PAUSE_AT is set (``phase`` or ``phase:n``, the n-th arrival at that phase,
default the first). On arrival the worker writes its pid to HEXDESIGN_PAUSE_FILE and sleeps until it
is killed. Phases, in the order an evaluation passes them: claim (slot claimed, nothing drawn), generation (CMA-ES: before a
generation's points are written), rejection (feasible_only, a Sobol or random slot: a draw that cannot hover, its
Sobol index reserved, no trial written for it), rejection_trial (its trial written RUNNING, not yet recorded in the
ledger), rejection_recorded (recorded as the draw's one trial, not told), rejection_tell (tagged rejected, not yet
COMPLETE), ask (inside the sampler; for a slot's own point, drawn and not yet stored), reject (feasible_only, a
sampler's suggestion: a draw that cannot hover marked rejected, not yet told), created (trial written, evaluation not
started), mlflow_start, evaluate, rung (a halving boundary reached, its value not yet reported to the pruner), telling
(outcome durable, nothing told), mlflow_end, tell, told.

`start_gate` holds a spare worker of the chaos benchmark before it opens its study (its imports done), so a
restart after a kill enters the study at once however slow the machine's imports are.
"""

from __future__ import annotations

import os
import time

REJECTION_PHASES = ("rejection", "rejection_trial", "rejection_recorded", "rejection_tell")  # a Sobol or random slot's rejected draw
PHASES = ("claim", "generation", *REJECTION_PHASES, "ask", "reject", "created", "mlflow_start", "evaluate", "rung", "telling",
          "mlflow_end", "tell", "told")
_arrivals: dict[str, int] = {}


def pause_point(phase: str) -> None:
    spec = os.environ.get("HEXDESIGN_PAUSE_AT")
    if not spec:
        return
    name, _, nth = spec.partition(":")
    if name != phase:
        return
    _arrivals[phase] = _arrivals.get(phase, 0) + 1
    if _arrivals[phase] != int(nth or 1):
        return
    path = os.environ.get("HEXDESIGN_PAUSE_FILE")
    if path:
        with open(path + ".tmp", "w") as f:
            f.write(f"{os.getpid()} {phase}\n")
        os.replace(path + ".tmp", path)
    while True:
        time.sleep(3600)


def start_gate() -> None:
    """Inactive unless HEXDESIGN_START_GATE is set: write ``<gate>.ready``, wait until the gate file exists, and take
    its text (when not empty) as the HEXDESIGN_PAUSE_AT this worker is armed with."""
    gate = os.environ.get("HEXDESIGN_START_GATE")
    if not gate:
        return
    with open(gate + ".ready", "w") as f:
        f.write(f"{os.getpid()}\n")
    while not os.path.exists(gate):
        time.sleep(0.02)
    with open(gate) as f:
        spec = f.read().strip()
    if spec:
        os.environ["HEXDESIGN_PAUSE_AT"] = spec
