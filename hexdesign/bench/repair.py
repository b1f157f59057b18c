"""Repair time of random designs on one CPU core (median, 95th percentile, fraction repaired)."""

from __future__ import annotations

import time

import numpy as np

from hexdesign.design.mass import mass_properties
from hexdesign.design.repair import repair


def bench_repair(encoding, constants, n_designs: int, seed: int = 0, progress=None) -> dict:
    rng = np.random.default_rng(seed)
    times, changed = [], []
    for k in range(n_designs):
        layout = encoding.layout(rng.random(encoding.dim))
        t0 = time.perf_counter()
        res = repair(layout, constants, seed=k)
        times.append(time.perf_counter() - t0)
        changed.append(res.changed)
        if progress:
            progress()
    # reference measured in the same run: one mass-properties evaluation (cheap geometry work)
    t0 = time.perf_counter()
    for _ in range(200):
        mass_properties(layout, constants)
    ref = (time.perf_counter() - t0) / 200
    t = np.array(times)
    return {
        "n_designs": n_designs, "median_s": float(np.median(t)), "p95_s": float(np.percentile(t, 95)),
        "max_s": float(t.max()), "fraction_repaired": float(np.mean(changed)),
        "median_over_mass_properties": float(np.median(t) / ref),
    }
