"""Throughput of q designs evaluated together in one simulation against the same q one after another."""

from __future__ import annotations

import time

import torch

from hexdesign.evaluation.halving import AirframeEvaluator


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def bench_batch(airframes: list, evaluator: AirframeEvaluator) -> dict:
    dev = evaluator.sim_cfg.device
    evaluator.evaluate_many(airframes[:1])  # compile kernels, warm up
    _sync(dev)
    t0 = time.perf_counter()
    evaluator.evaluate_many(airframes)
    _sync(dev)
    together = time.perf_counter() - t0
    t0 = time.perf_counter()
    for af in airframes:
        evaluator.evaluate(af)
    _sync(dev)
    sequential = time.perf_counter() - t0
    q = len(airframes)
    return {"q": q, "together_s": together, "sequential_s": sequential, "speedup": sequential / together,
            "evaluations_per_hour_together": 3600 * q / together, "evaluations_per_hour_sequential": 3600 * q / sequential}
