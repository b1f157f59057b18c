"""One CUDA-graph wrapper for the trainer's two phases (the rollout and the update).

`GraphedCall(fn)` runs `fn()` eagerly for its first call (warm-up: kernels compiled, Adam's state and
cuBLAS workspaces allocated), captures it whole into a CUDA graph on the second and replays that graph
from then on: one launch instead of hundreds of small kernels. `fn` must read and write only tensors
that persist between calls (static inputs and outputs); a replay returns the outputs of the capture,
rewritten in place. Disabled (CPU, or turned off in conf/ppo), every call is eager. A capture that fails
(e.g. a warp or driver version that cannot join torch's capture) warns once and runs eagerly from then on.
"""

from __future__ import annotations

import warnings

import torch


class GraphedCall:
    def __init__(self, fn, enabled: bool, device: torch.device, name: str, warmup_on_side_stream: bool = False):
        """warmup_on_side_stream: run the eager warm-up on a side stream (torch's advice for what a capture
        will allocate; not for the rollout, whose warp launches follow torch's current stream only in a capture)."""
        self.fn, self.enabled, self.device, self.name = fn, enabled, device, name
        self.warmup_on_side_stream = warmup_on_side_stream
        self.graph = None
        self.out = None  # the captured call's outputs (static tensors, rewritten by each replay)
        self.calls = 0

    def __call__(self):
        self.calls += 1
        if self.graph is not None:
            self.graph.replay()
            return self.out
        if not self.enabled:
            return self.fn()
        if self.calls == 1:
            return self._warm_up()
        graph = torch.cuda.CUDAGraph()
        generator = _cuda_generator(self.device)
        before = generator.clone_state() if generator is not None else None
        try:
            with torch.cuda.graph(graph):
                out = self.fn()
        except RuntimeError as e:
            # a capture that fails midway leaves torch's CUDA generator in capture mode (its capture never ended): every
            # later random draw of the process would then raise "Offset increment outside graph capture encountered
            # unexpectedly". Its state from before the capture is put back, so the eager fallback draws as it would have.
            if generator is not None:
                generator.graphsafe_set_state(before)
            warnings.warn(f"{self.name} CUDA-graph capture failed, running the {self.name} eagerly: {e}", stacklevel=2)
            self.enabled = False
            return self.fn()
        self.graph, self.out = graph, out
        graph.replay()  # a capture records without running
        return out

    def _warm_up(self):
        if not self.warmup_on_side_stream:
            return self.fn()
        side = torch.cuda.Stream(self.device)
        side.wait_stream(torch.cuda.current_stream(self.device))
        with torch.cuda.stream(side):
            out = self.fn()
        torch.cuda.current_stream(self.device).wait_stream(side)
        return out


def _cuda_generator(device: torch.device):
    """torch's default CUDA generator of `device`, the one a capture puts in capture mode (None where there is none:
    the CPU tests pretend to capture)."""
    generators = torch.cuda.default_generators
    index = device.index if device.index is not None else (torch.cuda.current_device() if torch.cuda.is_available() else 0)
    return generators[index] if index < len(generators) else None
