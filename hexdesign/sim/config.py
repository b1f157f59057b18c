"""Simulation, task and motor-model settings (conf/sim, conf/task, conf/motor). SI units, degrees named *_deg."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List

from hexdesign.errors import ConfigError


@dataclass
class TaskConfig:
    """A distribution of gate sequences. Each new gate = previous + (spacing, dy, dz) with
    dy ~ U(lateral_m), dz ~ U(vertical_m), plus, with probability jump_probability, a jump of
    +-U(jump_lateral_m) in y and U(jump_vertical_m) in z. Task A and task B are two settings."""

    name: str = "task_b"
    gate_size_m: float = 0.5  # side of the square gate
    gate_spacing_m: float = 0.25
    lateral_m: List[float] = field(default_factory=lambda: [0.0, 0.0])
    vertical_m: List[float] = field(default_factory=lambda: [0.0, 0.0])
    jump_probability: float = 0.05  # the paper's Pr
    jump_lateral_m: List[float] = field(default_factory=lambda: [0.5, 0.7])  # |dy| of a jump
    jump_vertical_m: List[float] = field(default_factory=lambda: [-0.1, 0.1])
    episode_s: float = 5.0
    init_x_m: List[float] = field(default_factory=lambda: [-1.0, -0.5])
    init_y_m: List[float] = field(default_factory=lambda: [-0.5, 0.5])
    init_z_m: List[float] = field(default_factory=lambda: [-0.5, 0.5])
    init_yaw_deg: float = 30.0  # yaw ~ U[-init_yaw_deg, init_yaw_deg]
    init_speed_mps: float = 0.2  # each velocity component ~ U[-v, v]
    init_rate_deg_s: float = 11.46  # each body rate ~ U[-w, w]
    crash_tilt_deg: float = 135.0  # body z more than this from world up ends the episode
    c_crash_min: float = 1.0  # crash penalty weight is max(c, c_crash_min); 0 is the paper's literal formula

    def validate(self, prefix: str = "task") -> None:
        for name in ("lateral_m", "vertical_m", "jump_lateral_m", "jump_vertical_m", "init_x_m", "init_y_m", "init_z_m"):
            v = getattr(self, name)
            if len(v) != 2 or v[0] > v[1]:
                raise ConfigError(f"{prefix}.{name}", f"must be [low, high] with low <= high, got {list(v)}")
        if not 0.0 <= self.jump_probability <= 1.0:
            raise ConfigError(f"{prefix}.jump_probability", f"must be in [0, 1], got {self.jump_probability}")
        for name in ("gate_size_m", "gate_spacing_m", "episode_s"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{prefix}.{name}", f"must be positive, got {getattr(self, name)}")


@dataclass
class MotorConfig:
    """Rotor-speed dynamics. first_order: dn/dt = (u - n)/tau (tau_up when speeding up).
    second_order: n'' = wn^2 (u - n) - 2 zeta wn n', with |n'| <= rate limit (paper §V)."""

    kind: str = "first_order"
    tau_up_s: float = 0.047
    tau_down_s: float = 0.047
    wn_rad_s: float = 40.0
    zeta: float = 0.9
    rate_limit_rps_per_s: float = 6000.0

    def validate(self, prefix: str = "motor") -> None:
        if self.kind not in ("first_order", "second_order"):
            raise ConfigError(f"{prefix}.kind", f"must be 'first_order' or 'second_order', got '{self.kind}'")
        for name in ("tau_up_s", "tau_down_s", "wn_rad_s", "rate_limit_rps_per_s"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{prefix}.{name}", f"must be positive, got {getattr(self, name)}")


@dataclass
class SimConfig:
    device: str = "cpu"  # "cpu" or "cuda" (or "cuda:N")
    dt_s: float = 0.01  # physics and control step: one physics step per action
    max_body_rate_rad_s: float = 64.0  # body-rate magnitude clamp (Isaac Gym's default)
    cuda_graph: bool = True  # replay the step as a CUDA graph on GPUs
    fast_math: bool = True  # CUDA approximate math in the step kernel (~10 % faster on an H100; CPU builds are exact)
    block_dim: int = 256  # CUDA threads per block of the step kernel
    cpu_threads: int = 0  # torch intra-op threads: 0 = the usable cores (affinity, cgroup quota); hexdesign/threads.py
