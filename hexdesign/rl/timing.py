"""Seconds spent in the phases of a training loop (rollout, update) without synchronizing the host.

On CUDA each mark is an event recorded on the current stream, and the elapsed times are read only
when `collect()` is called (once per halving stage), so timing does not stall the GPU's queue;
on CPU the work is synchronous and a mark is the wall clock.
"""

from __future__ import annotations

import time
from collections import defaultdict

import torch


class PhaseTimer:
    def __init__(self, device: torch.device):
        self.cuda = device.type == "cuda"
        self._spans: list[tuple[str, object, object]] = []

    def mark(self):
        if not self.cuda:
            return time.perf_counter()
        event = torch.cuda.Event(enable_timing=True)
        event.record()
        return event

    def add(self, phase: str, start, end) -> None:
        self._spans.append((phase, start, end))

    def collect(self) -> dict[str, float]:
        """Seconds per phase since the last collect (waits for the recorded CUDA work to finish)."""
        seconds: dict[str, float] = defaultdict(float)
        for phase, start, end in self._spans:
            if self.cuda:
                end.synchronize()
                seconds[phase] += start.elapsed_time(end) / 1000.0
            else:
                seconds[phase] += end - start
        self._spans.clear()
        return dict(seconds)
