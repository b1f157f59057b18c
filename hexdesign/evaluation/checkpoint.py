"""Checkpoints of a sequential-halving evaluation, written at each stage boundary.

A checkpoint holds everything the evaluation continues from: the runs still training (weights, Adam's
moments, normalizers, learning rates, random generators; BatchedPPO.state_dict), which runs those are,
and the bookkeeping so far (per-seed records, training curves, environment steps, timings). Every
simulation of a stage starts from its own seed, so nothing of the simulator needs saving: an evaluation
continued from the checkpoint of stage k ends with bitwise the result of one never interrupted (CPU).

Files are written atomically (a temporary file beside it, flushed, then renamed over the old
one), so a kill at any instant leaves the previous checkpoint or the new one, never half of one. Each
carries a fingerprint of what it measures (configs, airframes, seed offsets): a checkpoint of another
evaluation in the same place is ignored (and replaced at the next boundary), never resumed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
from pathlib import Path

import numpy as np
import torch

from hexdesign.errors import WriteFailedError
from hexdesign.files import atomic_write

log = logging.getLogger(__name__)

FORMAT = 1
# how an evaluation runs, not what it computes: a checkpoint resumes across them (e.g. a retry on another GPU)
RUN_ONLY = {"device", "cpu_threads"}


def _canonical(x):
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _canonical(getattr(x, f.name)) for f in dataclasses.fields(x) if f.name not in RUN_ONLY}
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, dict):
        return {str(k): _canonical(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canonical(v) for v in x]
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    return x


def fingerprint(*parts) -> str:
    """sha256 of what an evaluation measures: dataclasses (configs, airframes), arrays and numbers."""
    text = json.dumps([FORMAT, *map(_canonical, parts)], sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def save(path: Path, state: dict) -> None:
    """torch.save to a temporary file beside `path`, fsync, then rename over `path` (hexdesign.files.atomic_write: a
    refused write, e.g. a full disk, is a WriteFailedError naming `path`, and the previous checkpoint stays)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise WriteFailedError(path, e) from e
    with atomic_write(path) as tmp, open(tmp, "wb") as f:
        torch.save(state, f)
        f.flush()
        os.fsync(f.fileno())


def load(path: Path | None, expected: str) -> dict | None:
    """The checkpoint at `path` if it belongs to the evaluation with fingerprint `expected`, else None."""
    if path is None or not Path(path).is_file():
        return None
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - an unreadable file is no checkpoint: start over, say so
        log.warning("ignoring the unreadable checkpoint %s (%s: %s); the evaluation starts from the beginning", path, type(e).__name__, e)
        return None
    if not isinstance(state, dict) or state.get("fingerprint") != expected:
        log.warning("ignoring %s: it is the checkpoint of another evaluation (other settings, airframes or seeds); "
                    "the evaluation starts from the beginning and replaces it", path)
        return None
    return state
