"""The simulator's per-environment buffers, declared once.

One table of fields (name, shape per environment, element type) yields everything that used to be
written out by hand in several places: the torch buffers (`allocate`), their zero-copy warp views,
the warp structs the kernels take (`EnvState` for the state, `StepOutputs` for what a step writes),
and the state record that the float64 reference, the tests' snapshots and the benchmark's eager
side read (`Simulator.state_record()`).

Layout rule (structure of arrays, coalesced in the kernel): a field whose element is a warp vector
(vec3, quat) is stored (N, len) and viewed as a 1-D array of vectors; a scalar field is (N,); a field
with a per-environment shape K is stored (prod K, N) and exposed as the (N, *K) view of that storage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import warp as wp

OBS_DIM = 15
N_DR_SCALES = 5  # mass, inertia, k_f, c_q, motor time constants
WRENCH_DIM = 6  # body-frame force and torque

# why an episode ended (`ep_end`): one bit per rule of the step kernel, several where rules fire in the same step
# (these are all: no ground, ceiling, bounds or body-rate rule ends an episode; the body rate is clamped)
END_TIME_LIMIT = 1  # task.episode_s flown (truncated, not a crash)
END_DISTANCE = 2  # farther from the next gate than its closest approach so far + 0.5 + 2c m (C_dist)
END_TILT = 4  # body z more than task.crash_tilt_deg from world up (C_orient)
END_NON_FINITE = 8  # a NaN or infinite state (a crash)
END_RULES = {"time_limit": END_TIME_LIMIT, "distance": END_DISTANCE, "tilt": END_TILT, "non_finite": END_NON_FINITE}


def end_reason(bits: int) -> str:
    """The rules of `ep_end` by name, '+' between those that fired together: 'tilt', 'distance+tilt'."""
    return "+".join(name for name, bit in END_RULES.items() if int(bits) & bit) or "none"


@dataclass(frozen=True)
class Field:
    name: str
    shape: tuple = ()  # per environment; symbols: "motors", "slots" (action ring-buffer slots)
    dtype: type = float  # warp element type: float, wp.int32, wp.uint32, wp.uint8, wp.vec3, wp.quat
    fill: float = 0.0  # value at allocation
    doc: str = ""

    @property
    def vector(self) -> bool:
        return wp.types.type_is_vector(self.dtype) or wp.types.type_is_quaternion(self.dtype)


STATE_FIELDS = (
    Field("pos", dtype=wp.vec3, doc="position, world frame"),
    Field("quat", dtype=wp.quat, doc="attitude x, y, z, w (body to world)"),
    Field("vel", dtype=wp.vec3, doc="velocity, world frame"),
    Field("omega", dtype=wp.vec3, doc="body rates"),
    Field("speed", ("motors",), doc="rotor speeds (rev/s)"),
    Field("speed_rate", ("motors",), doc="rotor accelerations (second-order motor model)"),
    Field("gate", dtype=wp.vec3, doc="centre of the next gate"),
    Field("gate_prev", dtype=wp.vec3, doc="centre of the previous gate (the start position for the first)"),
    Field("d_best", doc="smallest distance to the current gate so far"),
    Field("steps", dtype=wp.int32, doc="steps into the episode"),
    Field("crossed", dtype=wp.int32, doc="gates crossed this episode"),
    Field("missed", dtype=wp.int32, doc="gates missed this episode"),
    Field("rng_state", dtype=wp.uint32, doc="the environment's own random stream"),
    Field("dr_scale", (N_DR_SCALES,), fill=1.0, doc="this episode's domain-randomization scales"),
    Field("latency", dtype=wp.int32, doc="this episode's action latency in steps"),
    Field("act_buf", ("slots", "motors"), doc="ring buffer of past actions (one slot without latency)"),
    Field("act_head", dtype=wp.int32, doc="slot of the newest action"),
)

OUTPUT_FIELDS = (
    Field("obs", (OBS_DIM,), doc="observation after the step (a new episode's first where one ended)"),
    Field("final_obs", (OBS_DIM,), doc="observation of the post-step state, for bootstrapping ended episodes"),
    Field("reward"),
    Field("terminated", dtype=wp.uint8, doc="crashed this step"),
    Field("truncated", dtype=wp.uint8, doc="timed out this step"),
    Field("gate_event", doc="instantaneous task performance: crossed - 10 missed this step"),
    Field("ep_crossed", doc="set when an episode ends: its counters"),
    Field("ep_missed"),
    Field("ep_end", dtype=wp.uint8, doc="set when an episode ends: the rules that ended it, END_* bits"),
    Field("disturbance", (WRENCH_DIM,), doc="body-frame force and torque pushed this step (written when on)"),
)

INPUT_FIELDS = (Field("actions", ("motors",), doc="commands in [-1, 1], read by the next step"),)

_TORCH = {float: torch.float32, wp.int32: torch.int32, wp.uint32: torch.int32, wp.uint8: torch.uint8}  # uint32: viewed by warp


def _warp_array_type(f: Field):
    if f.vector or not f.shape:
        return wp.array(dtype=f.dtype)
    return wp.array2d(dtype=f.dtype)


def make_struct(name: str, fields: tuple, doc: str):
    """A warp struct with one array per field, in table order."""
    cls = type(name, (), {"__annotations__": {f.name: _warp_array_type(f) for f in fields}, "__doc__": doc,
                          "__module__": "hexdesign.sim.kernels", "__qualname__": name})
    return wp.struct(cls)


@dataclass
class Buffer:
    storage: torch.Tensor  # what warp sees (K, N) or (N, len) or (N,)
    view: torch.Tensor  # what Python reads and writes, (N, ...)
    warp: object  # the zero-copy warp array


def allocate(fields: tuple, n: int, sizes: dict, device: torch.device) -> dict[str, Buffer]:
    """Torch buffers and their warp views for n environments; sizes resolves the shape symbols."""
    out = {}
    for f in fields:
        shape = tuple(sizes.get(s, s) for s in f.shape)
        if f.vector:
            length = f.dtype._length_
            storage = torch.full((n, length), f.fill, dtype=torch.float32, device=device)
            view = storage
        elif not shape:
            storage = torch.full((n,), f.fill, dtype=_TORCH[f.dtype], device=device)
            view = storage
        else:
            storage = torch.full((math.prod(shape), n), f.fill, dtype=_TORCH[f.dtype], device=device)
            view = storage.T.reshape(n, *shape)
        if f.dtype is wp.uint32:  # torch's int32 bits, read as uint32 by the kernels
            arr = wp.array(ptr=storage.data_ptr(), dtype=wp.uint32, shape=tuple(storage.shape), device=wp.device_from_torch(device))
        else:
            arr = wp.from_torch(storage, dtype=f.dtype if f.vector else None)
        out[f.name] = Buffer(storage, view, arr)
    return out


def fill_struct(struct, buffers: dict[str, Buffer], fields: tuple):
    for f in fields:
        setattr(struct, f.name, buffers[f.name].warp)
    return struct
