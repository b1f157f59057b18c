"""Helpers for simulator tests: random airframes and float64 snapshots of the warp state."""

from __future__ import annotations

import numpy as np

from hexdesign.design.airframe import Airframe
from hexdesign.design.poses import MotorLayout
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.simulator import Simulator


def random_airframe(rng, n_motors=6, name="rand") -> Airframe:
    """Tilted motors, an off-centre mass and a full (off-diagonal) inertia tensor."""
    ang = rng.uniform(0, 2 * np.pi, n_motors)
    pos = np.c_[0.15 * np.cos(ang), 0.15 * np.sin(ang), rng.uniform(-0.04, 0.04, n_motors)]
    axes = np.c_[rng.normal(0, 0.35, (n_motors, 2)), np.ones(n_motors)]
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    a = rng.normal(size=(3, 3))
    rot, _ = np.linalg.qr(a)
    inertia = rot @ np.diag(rng.uniform(2e-3, 6e-3, 3)) @ rot.T
    spins = np.where(np.arange(n_motors) % 2 == 0, 1.0, -1.0)
    return Airframe(name, MotorLayout(pos, axes, spins), 0.42, rng.uniform(-0.01, 0.01, 3), inertia, 2.308e-5, 0.01, 83.0, 400.0)


def make_sim(airframes, n_per_design, task=None, motor=None, sim=None, seed=0):
    design_id = np.repeat(np.arange(len(airframes)), n_per_design)
    return Simulator(airframes, design_id, task or TaskConfig(), motor or MotorConfig(), sim or SimConfig(), seed=seed)


def snapshot(sim) -> dict:
    """The simulator's state record (hexdesign.sim.state.STATE_FIELDS) in float64 / int64 NumPy, rng_state left out."""
    out = {}
    for k, t in sim.state_record().items():
        if k == "rng_state":
            continue
        t = t.detach().cpu()
        out[k] = t.long().numpy() if k == "design_id" else t.numpy().astype(np.float64 if t.is_floating_point() else np.int64)
    return out


def params64(sim) -> dict:
    return {k: v.cpu().numpy().astype(np.float64) for k, v in sim.params.items()}
