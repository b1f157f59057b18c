"""Batched multirotor simulation: N environments over D airframes, one warp launch per step.

All buffers are torch tensors shared zero-copy with warp, so a policy reads `obs` and writes
`actions` in place; `step()` neither allocates nor synchronizes with the host, and on CUDA it
replays a captured graph.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import torch
import warp as wp

from hexdesign.design.airframe import Airframe
from hexdesign.sim import kernels
from hexdesign.sim.config import MotorConfig, RandomizationConfig, SimConfig, TaskConfig
from hexdesign.sim.motor_model import MOTOR_MODELS, lag_decay
from hexdesign.sim.state import INPUT_FIELDS, OBS_DIM, OUTPUT_FIELDS, STATE_FIELDS, allocate, fill_struct

__all__ = ["OBS_DIM", "AirframeBatch", "Simulator", "init_warp"]

_WP_INIT = False


def init_warp() -> None:
    global _WP_INIT
    if not _WP_INIT:
        from hexdesign.quiet import init_warp_quietly

        init_warp_quietly()
        _WP_INIT = True


@dataclass
class AirframeBatch:
    """Per-design parameters stacked over D designs (float64 NumPy; the simulator casts)."""

    motor_pos: np.ndarray  # (D, M, 3) relative to the centre of mass
    motor_axis: np.ndarray  # (D, M, 3)
    motor_spin: np.ndarray  # (D, M)
    mass: np.ndarray  # (D,)
    inertia: np.ndarray  # (D, 3, 3)
    k_f: np.ndarray
    c_q: np.ndarray
    n_min: np.ndarray
    n_max: np.ndarray

    @staticmethod
    def stack(airframes: list[Airframe]) -> AirframeBatch:
        m = {a.n_motors for a in airframes}
        if len(m) != 1:
            raise ValueError(f"one simulation needs one motor count, got {sorted(m)}")
        f = lambda g: np.array([g(a) for a in airframes], dtype=float)
        return AirframeBatch(
            motor_pos=f(lambda a: a.layout.positions - a.com),
            motor_axis=f(lambda a: a.layout.axes),
            motor_spin=f(lambda a: a.layout.spins),
            mass=f(lambda a: a.mass),
            inertia=f(lambda a: a.inertia),
            k_f=f(lambda a: a.k_f),
            c_q=f(lambda a: a.c_q),
            n_min=f(lambda a: a.speed_min_rps),
            n_max=f(lambda a: a.speed_max_rps),
        )


class Simulator:
    def __init__(
        self,
        airframes: list[Airframe],
        design_id,
        task: TaskConfig,
        motor: MotorConfig,
        sim: SimConfig,
        seed: int = 0,
        domain_randomization: bool = True,
    ):
        """domain_randomization False flies the nominal airframe whatever sim.randomization says (the
        evaluation's measurement episodes); True applies it (training)."""
        init_warp()
        task.validate()
        motor.validate()
        sim.validate()
        if not domain_randomization and sim.randomization.enabled:
            sim = replace(sim, randomization=RandomizationConfig())
        self.task, self.motor, self.cfg = task, motor, sim
        self.device = torch.device(sim.device)
        if self.device.type == "cuda" and self.device.index is None:
            self.device = torch.device("cuda", torch.cuda.current_device())
        self.wp_device = wp.device_from_torch(self.device)
        self.design_id = torch.as_tensor(np.asarray(design_id), dtype=torch.int32, device=self.device)
        self.num_envs = int(self.design_id.numel())
        self.batch = AirframeBatch.stack(airframes)
        self.num_designs = len(airframes)
        self.num_motors = self.batch.motor_spin.shape[1]
        if self.num_envs == 0 or int(self.design_id.min()) < 0 or int(self.design_id.max()) >= self.num_designs:
            raise ValueError("design_id must index the given airframes")
        self.episode_steps = int(round(task.episode_s / sim.dt_s))
        self._alloc()
        # the step kernel compiled with only the optional paths these options use (sim.specialize_kernel)
        features = kernels.KernelFeatures.of(self._motor, self._opt) if sim.specialize_kernel else kernels.GENERIC
        self._step_kernel = kernels.step_kernel_for(self.num_motors, sim.fast_math, features)
        self._graph = None
        self.reset(seed)

    # ------------------------------------------------------------------ buffers
    def _alloc(self) -> None:
        """Every buffer from the field tables (hexdesign.sim.state), exposed as attributes of shape (N, ...)."""
        n, m, b, dev = self.num_envs, self.num_motors, self.batch, self.device
        f32 = lambda x: torch.as_tensor(np.ascontiguousarray(x), dtype=torch.float32, device=dev)
        self.params = {
            "motor_pos": f32(b.motor_pos), "motor_axis": f32(b.motor_axis), "motor_spin": f32(b.motor_spin),
            "mass": f32(b.mass), "inertia": f32(b.inertia), "inertia_inv": f32(np.linalg.inv(b.inertia)),
            "k_f": f32(b.k_f), "c_q": f32(b.c_q), "n_min": f32(b.n_min), "n_max": f32(b.n_max),
        }
        self.latency_slots = self.cfg.latency_slots
        sizes = {"motors": m, "slots": self.latency_slots}
        self._buffers = allocate(STATE_FIELDS + OUTPUT_FIELDS + INPUT_FIELDS, n, sizes, dev)
        for name, buf in self._buffers.items():
            setattr(self, name, buf.view)
        self.curriculum = torch.zeros(1, device=dev)
        self._curriculum_wp = wp.from_torch(self.curriculum)
        self._structs()

    def state_record(self) -> dict[str, torch.Tensor]:
        """The per-environment state (STATE_FIELDS), (N, ...) views of the live buffers, with design_id:
        what hexdesign.sim.reference.step takes and returns."""
        return {"design_id": self.design_id, **{f.name: getattr(self, f.name) for f in STATE_FIELDS}}

    # ------------------------------------------------------------------ launches
    def _structs(self) -> None:
        """The warp structs the kernels take, built from the buffers and the configs."""
        t, mo, c = self.task, self.motor, self.cfg
        self._state = fill_struct(kernels.EnvState(), self._buffers, STATE_FIELDS)
        self._out = fill_struct(kernels.StepOutputs(), self._buffers, OUTPUT_FIELDS)
        af = self._airframes = kernels.Airframes()
        af.design_id = wp.from_torch(self.design_id)
        vec = {"motor_pos": wp.vec3, "motor_axis": wp.vec3, "inertia": wp.mat33, "inertia_inv": wp.mat33}
        for name, v in self.params.items():
            setattr(af, name, wp.from_torch(v, dtype=vec.get(name)))
        mp = self._motor = kernels.MotorParams()
        mp.kind = getattr(kernels, MOTOR_MODELS.get(mo.kind, "motor.kind").kernel_branch)
        mp.decay_up, mp.decay_down = lag_decay(c.dt_s, mo.tau_up_s, mo.discretization), lag_decay(c.dt_s, mo.tau_down_s, mo.discretization)
        mp.wn, mp.zeta, mp.rate_limit = mo.wn_rad_s, mo.zeta, mo.rate_limit_rps_per_s
        init = kernels.InitRanges()
        init.lo = wp.vec3(t.init_x_m[0], t.init_y_m[0], t.init_z_m[0])
        init.hi = wp.vec3(t.init_x_m[1], t.init_y_m[1], t.init_z_m[1])
        init.yaw, init.vel, init.rate = math.radians(t.init_yaw_deg), t.init_speed_mps, math.radians(t.init_rate_deg_s)
        g = kernels.GateSampler()
        g.spacing, g.jump_p = t.gate_spacing_m, t.jump_probability
        (g.lat_lo, g.lat_hi), (g.ver_lo, g.ver_hi) = t.lateral_m, t.vertical_m
        (g.jlat_lo, g.jlat_hi), (g.jver_lo, g.jver_hi) = t.jump_lateral_m, t.jump_vertical_m
        tp = self._task_params = kernels.TaskParams()
        tp.gate_half, tp.episode_steps = 0.5 * t.gate_size_m, self.episode_steps
        tp.crash_tilt_cos, tp.c_crash_min = math.cos(math.radians(t.crash_tilt_deg)), t.c_crash_min
        tp.gates, tp.init = g, init
        self._weights = self._reward_weights()
        self._opt = self._options()

    def _reward_weights(self) -> kernels.RewardWeights:
        r, w = self.task.reward, kernels.RewardWeights()
        w.progress, w.path, w.heading, w.crash, w.gates = r.progress, r.path, r.heading, r.crash, r.gates
        w.no_progress, w.no_progress_margin = r.no_progress, r.no_progress_margin_m
        w.body_rate, w.body_rate_free = r.body_rate, r.body_rate_free_rad_s
        w.tilt, w.tilt_free = r.tilt, math.radians(r.tilt_free_deg)
        return w

    def _options(self) -> kernels.SimOptions:
        """The kernels' SimOptions from hexdesign/conf/sim and hexdesign/conf/motor (every option off by default)."""
        c, mo, o = self.cfg, self.motor, kernels.SimOptions()
        o.dt, o.max_rate = c.dt_s, c.max_body_rate_rad_s
        lags = {"exact": kernels.LAG_EXACT, "discrete_euler": kernels.LAG_DISCRETE_EULER, "discrete_rk4": kernels.LAG_DISCRETE_RK4}
        o.lag = lags[mo.discretization]
        o.tau_up, o.tau_down = mo.tau_up_s, mo.tau_down_s
        o.reset_uniform_thrust = int(mo.reset == "uniform_thrust")
        o.lin_damp = max(0.0, 1.0 - c.dt_s * c.damping.linear_per_s)
        o.ang_damp = max(0.0, 1.0 - c.dt_s * c.damping.angular_per_s)
        dg = c.drag
        o.drag = int(any(any(x) for x in (dg.linear_n_s_per_m, dg.quadratic_n_s2_per_m2, dg.angular_linear_nm_s, dg.angular_quadratic_nm_s2)))
        o.drag_lin, o.drag_quad = wp.vec3(*dg.linear_n_s_per_m), wp.vec3(*dg.quadratic_n_s2_per_m2)
        o.drag_ang_lin, o.drag_ang_quad = wp.vec3(*dg.angular_linear_nm_s), wp.vec3(*dg.angular_quadratic_nm_s2)
        o.dist_p = c.disturbance.probability
        o.dist_force, o.dist_torque = wp.vec3(*c.disturbance.force_n), wp.vec3(*c.disturbance.torque_nm)
        nz = c.obs_noise
        o.noise_gate, o.noise_att, o.noise_vel, o.noise_rate = nz.gate_m, nz.attitude_rad, nz.vel_mps, nz.rate_rad_s
        o.noise = int(max(nz.gate_m, nz.attitude_rad, nz.vel_mps, nz.rate_rad_s) > 0)
        o.latency_slots, o.latency_base = self.latency_slots, c.action_latency_steps
        r = c.randomization
        o.dr_scales = int(r.scales_on)
        o.dr_lo = kernels.vec5(*[getattr(r, k)[0] for k in r.SCALES])
        o.dr_hi = kernels.vec5(*[getattr(r, k)[1] for k in r.SCALES])
        o.dr_lat_lo, o.dr_lat_hi = int(r.latency_extra_steps[0]), int(r.latency_extra_steps[1])
        return o

    def reset(self, seed: int = 0) -> torch.Tensor:
        wp.launch(kernels.reset_kernel, dim=self.num_envs, device=self.wp_device,
                  inputs=[int(seed), self._airframes, self._task_params, self._opt, self._state, self._out])
        return self.obs

    def stagger_episodes(self, seed: int = 0) -> None:
        """Put each environment's current episode at a random step in [0, episode length), so its first
        episode times out early and the episodes of different environments run out of phase (otherwise
        every rollout of a policy that no longer crashes sees all environments at the same episode step)."""
        g = torch.Generator().manual_seed(int(seed))
        self.steps.copy_(torch.randint(0, self.episode_steps, (self.num_envs,), generator=g, dtype=torch.int32))

    def sample_gate_offsets(self, n: int, seed: int = 0) -> torch.Tensor:
        """n draws of next-gate offsets from this task's distribution (the kernel's own sampler)."""
        out = torch.zeros(n, 3, device=self.device)
        wp.launch(kernels.gate_offsets_kernel, dim=n, inputs=[int(seed), self._task_params.gates, wp.from_torch(out, dtype=wp.vec3)],
                  device=self.wp_device)
        return out

    def _launch_step(self, stream=None) -> None:
        inputs = [self._airframes, self._motor, self._task_params, self._weights, self._opt, self._curriculum_wp,
                  self._buffers["actions"].warp, self._state, self._out]
        wp.launch(self._step_kernel, dim=self.num_envs, inputs=inputs, device=self.wp_device, block_dim=self.cfg.block_dim, stream=stream)

    def step(self, actions: torch.Tensor | None = None) -> None:
        """Advance every environment one control step. Pass actions, or write them into `self.actions`.
        Inside a torch CUDA-graph capture (a whole graphed rollout) the launch joins the capturing stream."""
        if actions is not None:
            self.actions.copy_(actions)
        if self.wp_device.is_cuda and torch.cuda.is_current_stream_capturing():
            self._launch_step(stream=wp.stream_from_torch(torch.cuda.current_stream(self.device)))
        elif self.wp_device.is_cuda and self.cfg.cuda_graph:
            if self._graph is None:
                self._launch_step()  # compile and warm up outside the capture
                with wp.ScopedCapture(device=self.wp_device, force_module_load=False) as cap:
                    self._launch_step()
                self._graph = cap.graph
                return
            wp.capture_launch(self._graph)
        else:
            self._launch_step()

    def set_curriculum(self, c: float) -> None:
        self.curriculum.fill_(float(c))

    @property
    def done(self) -> torch.Tensor:
        return (self.terminated | self.truncated).bool()

    def hover_actions(self, thrusts_per_design: np.ndarray) -> torch.Tensor:
        """Actions that command the rotor speeds giving the given per-design thrusts (D, M)."""
        b = self.batch
        n = np.sqrt(np.asarray(thrusts_per_design) / b.k_f[:, None])
        a = 2.0 * (n - b.n_min[:, None]) / (b.n_max - b.n_min)[:, None] - 1.0
        return torch.as_tensor(a, dtype=torch.float32, device=self.device)[self.design_id.long()]
