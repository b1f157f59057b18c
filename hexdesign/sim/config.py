"""Simulation, task and motor-model settings (hexdesign/conf/sim, hexdesign/conf/task, hexdesign/conf/motor). SI units, degrees named *_deg."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List

from hexdesign.errors import ConfigError
from hexdesign.sim.devices import check_device
from hexdesign.validation import at_least, finite, in_range, non_negative, one_of, positive, vector

DT_RANGE_S = (1e-4, 0.1)  # a physics step outside this is a typo (0.01 is 100 Hz): too slow to simulate, or unstable
EPISODE_MAX_S = 600.0


@dataclass
class RewardConfig:
    """The reward's weights and margins (paper §III-E; DESIGN.md §8 reads its terms), per step:

    progress * R_pos - path * max(|R_pos| P_path, 0) (1 - c) - no_progress * max(d - d_best - no_progress_margin_m, 0)
    - body_rate * max(|w| - body_rate_free_rad_s, 0) - tilt * max(alpha_z - tilt_free_deg, 0) - heading * alpha_y
    - crash * (C_dist + C_orient) max(c, task.c_crash_min) + gates * (crossed - 10 missed),

    R_pos = (|p_prev - s| - |p - s|)(1 - c). A non-finite state scores -crash max(c, c_crash_min). The warp
    kernel and the float64 reference (hexdesign.sim.reference) both read these."""

    progress: float = 1.0
    path: float = 2.0
    no_progress: float = 2.0
    no_progress_margin_m: float = 0.5
    body_rate: float = 2.0
    body_rate_free_rad_s: float = 10.0
    tilt: float = 2.0
    tilt_free_deg: float = 90.0
    heading: float = 0.01
    crash: float = 100.0
    gates: float = 10.0  # the miss weight of 10 inside the gate term is the task performance's own (DESIGN.md §8)

    def validate(self, prefix: str = "task.reward") -> None:
        for name in ("progress", "path", "no_progress", "no_progress_margin_m", "body_rate", "body_rate_free_rad_s", "tilt", "heading",
                     "crash", "gates"):
            finite(f"{prefix}.{name}", getattr(self, name))
        for name in ("no_progress_margin_m", "body_rate_free_rad_s"):  # free allowances: a negative one penalises the hover itself
            non_negative(f"{prefix}.{name}", getattr(self, name))
        in_range(f"{prefix}.tilt_free_deg", self.tilt_free_deg, 0.0, 180.0)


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
    reward: RewardConfig = field(default_factory=RewardConfig)

    def validate(self, prefix: str = "task") -> None:
        for name in ("lateral_m", "vertical_m", "jump_lateral_m", "jump_vertical_m", "init_x_m", "init_y_m", "init_z_m"):
            v = getattr(self, name)
            if len(v) != 2 or vector(f"{prefix}.{name}", v, 2)[0] > v[1]:
                raise ConfigError(f"{prefix}.{name}", f"must be [low, high] with low <= high, got {list(v)}")
        in_range(f"{prefix}.jump_probability", self.jump_probability, 0.0, 1.0)
        for name in ("gate_size_m", "gate_spacing_m"):
            positive(f"{prefix}.{name}", getattr(self, name))
        in_range(f"{prefix}.episode_s", self.episode_s, 0.0, EPISODE_MAX_S, low_open=True)
        for name in ("init_yaw_deg", "init_speed_mps", "init_rate_deg_s", "c_crash_min"):
            non_negative(f"{prefix}.{name}", getattr(self, name))
        in_range(f"{prefix}.crash_tilt_deg", self.crash_tilt_deg, 0.0, 180.0, low_open=True)
        self.reward.validate(f"{prefix}.reward")


MOTOR_DISCRETIZATIONS = ("exact", "discrete_euler", "discrete_rk4")
MOTOR_RESETS = ("n_min", "uniform_thrust")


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
    # first_order only. exact: n += (u - n)(1 - exp(-dt/tau)). discrete_euler / discrete_rk4: Aerial Gym's
    # use_discrete_approximation, dn/dt = (u - n)/(dt + tau) integrated by one Euler or one RK4 step (less responsive)
    discretization: str = "exact"
    reset: str = "n_min"  # speeds at an episode start: n_min, or uniform_thrust (each motor's thrust ~ U[T_min, T_max])

    def validate(self, prefix: str = "motor") -> None:
        from hexdesign.sim.motor_model import MOTOR_MODELS

        MOTOR_MODELS.check(f"{prefix}.kind", self.kind)
        one_of(f"{prefix}.discretization", self.discretization, MOTOR_DISCRETIZATIONS)
        one_of(f"{prefix}.reset", self.reset, MOTOR_RESETS)
        for name in ("tau_up_s", "tau_down_s", "wn_rad_s", "zeta", "rate_limit_rps_per_s"):
            positive(f"{prefix}.{name}", getattr(self, name))


def _vec3(prefix: str, name: str, v, nonnegative: bool = True) -> None:
    vector(f"{prefix}.{name}", list(v), 3)  # three finite numbers
    if nonnegative and min(v) < 0:
        raise ConfigError(f"{prefix}.{name}", f"must be three {'non-negative ' if nonnegative else ''}numbers (body x, y, z), got {list(v)}")


def _range(prefix: str, name: str, v, positive: bool = True) -> None:
    vector(f"{prefix}.{name}", list(v), 2)  # two finite numbers
    if len(v) != 2 or v[0] > v[1] or (positive and v[0] <= 0):
        raise ConfigError(f"{prefix}.{name}", f"must be [low, high] with {'0 < ' if positive else ''}low <= high, got {list(v)}")


@dataclass
class DampingConfig:
    """PhysX rigid-body damping (what Isaac Gym's linear_damping / angular_damping set): after each step's
    forces, v *= max(0, 1 - dt c) and w *= max(0, 1 - dt c_w) (PhysX bodyCoreComputeUnconstrainedVelocity)."""

    linear_per_s: float = 0.0
    angular_per_s: float = 0.0


@dataclass
class DragConfig:
    """Aerodynamic drag along the body axes: F_b = -(linear v_b + quadratic |v_b| v_b) and
    tau_b = -(angular_linear w + angular_quadratic |w| w), per axis, with v_b the body-frame velocity."""

    linear_n_s_per_m: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    quadratic_n_s2_per_m2: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    angular_linear_nm_s: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    angular_quadratic_nm_s2: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class DisturbanceConfig:
    """Random pushes: each step, with this probability per environment, a body-frame force and torque with
    each component ~ U[-max, max] act for that step (Aerial Gym's apply_disturbance)."""

    probability: float = 0.0
    force_n: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    torque_nm: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class ObsNoiseConfig:
    """Zero-mean Gaussian noise on what the policy sees (the state stays exact), sigma per group:
    gate - position, attitude (a random rotation with this sigma per body axis), velocity, body rates."""

    gate_m: float = 0.0
    attitude_rad: float = 0.0
    vel_mps: float = 0.0
    rate_rad_s: float = 0.0


@dataclass
class RandomizationConfig:
    """Domain randomization for training (paper §V): at every episode start each environment draws a scale
    ~ U[low, high] per quantity and extra action latency ~ U{low..high} steps. [1, 1] and [0, 0]: off.
    motor_tau_scale scales the first-order time constants (and 1/wn of the second-order model).
    Measurement episodes of the evaluation always fly the nominal airframe."""

    mass_scale: List[float] = field(default_factory=lambda: [1.0, 1.0])
    inertia_scale: List[float] = field(default_factory=lambda: [1.0, 1.0])
    k_f_scale: List[float] = field(default_factory=lambda: [1.0, 1.0])
    c_q_scale: List[float] = field(default_factory=lambda: [1.0, 1.0])
    motor_tau_scale: List[float] = field(default_factory=lambda: [1.0, 1.0])
    latency_extra_steps: List[int] = field(default_factory=lambda: [0, 0])

    SCALES = ("mass_scale", "inertia_scale", "k_f_scale", "c_q_scale", "motor_tau_scale")

    @property
    def scales_on(self) -> bool:
        return any(list(getattr(self, n)) != [1.0, 1.0] for n in self.SCALES)

    @property
    def enabled(self) -> bool:
        return self.scales_on or list(self.latency_extra_steps) != [0, 0]


@dataclass
class SimConfig:
    device: str = "cpu"  # "cpu" or "cuda" (or "cuda:N")
    dt_s: float = 0.01  # physics and control step: one physics step per action
    max_body_rate_rad_s: float = 64.0  # body-rate magnitude clamp (Isaac Gym's default; Aerial Gym's robots: 100)
    cuda_graph: bool = True  # replay the step as a CUDA graph on GPUs
    fast_math: bool = True  # CUDA approximate math in the step kernel (~10 % faster on an H100; CPU builds are exact)
    block_dim: int = 256  # CUDA threads per block of the step kernel
    # compile the step kernel with only the optional paths the options use (false: every path compiled in and
    # checked at run time, one kernel for all options; the same steps bit for bit, BENCHMARKS.md compares them)
    specialize_kernel: bool = True
    action_latency_steps: int = 0  # the motors receive the action of k control steps ago (per-environment ring buffer)
    damping: DampingConfig = field(default_factory=DampingConfig)
    drag: DragConfig = field(default_factory=DragConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    obs_noise: ObsNoiseConfig = field(default_factory=ObsNoiseConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)

    cpu_threads: int = 0  # torch intra-op threads: 0 = one per process, N = N capped at the usable cores; hexdesign/threads.py

    @property
    def latency_slots(self) -> int:
        """Slots of the per-environment action ring buffer: the largest latency + 1."""
        return self.action_latency_steps + int(self.randomization.latency_extra_steps[1]) + 1

    def validate(self, prefix: str = "sim") -> None:
        check_device(f"{prefix}.device", self.device, usable=False)
        in_range(f"{prefix}.dt_s", self.dt_s, *DT_RANGE_S, low_open=True)
        positive(f"{prefix}.max_body_rate_rad_s", self.max_body_rate_rad_s)
        at_least(f"{prefix}.block_dim", self.block_dim, 1)
        if self.block_dim > 1024 or self.block_dim % 32:
            raise ConfigError(f"{prefix}.block_dim", f"must be a multiple of 32 up to 1024 (CUDA threads per block), got {self.block_dim}")
        at_least(f"{prefix}.cpu_threads", self.cpu_threads, 0)
        at_least(f"{prefix}.action_latency_steps", self.action_latency_steps, 0)
        for name in ("linear_per_s", "angular_per_s"):
            non_negative(f"{prefix}.damping.{name}", getattr(self.damping, name))
        for name in ("linear_n_s_per_m", "quadratic_n_s2_per_m2", "angular_linear_nm_s", "angular_quadratic_nm_s2"):
            _vec3(f"{prefix}.drag", name, getattr(self.drag, name))
        in_range(f"{prefix}.disturbance.probability", self.disturbance.probability, 0.0, 1.0)
        for name in ("force_n", "torque_nm"):
            _vec3(f"{prefix}.disturbance", name, getattr(self.disturbance, name))
        for name in ("gate_m", "attitude_rad", "vel_mps", "rate_rad_s"):
            non_negative(f"{prefix}.obs_noise.{name}", getattr(self.obs_noise, name))
        r = self.randomization
        for name in RandomizationConfig.SCALES:
            _range(f"{prefix}.randomization", name, getattr(r, name))
        _range(f"{prefix}.randomization", "latency_extra_steps", r.latency_extra_steps, positive=False)
        if r.latency_extra_steps[0] < 0:
            raise ConfigError(f"{prefix}.randomization.latency_extra_steps", f"must be >= 0, got {list(r.latency_extra_steps)}")
