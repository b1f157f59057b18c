"""Warp kernels: one fused launch per control step for N environments.

Everything per step lives here: motor dynamics, per-motor thrust and spin drag, rigid-body
integration (quaternion, world velocity, body rates, full inertia with the gyroscopic term), gate
crossing and missing, crash checks, reward terms, observations and auto-reset. State is stored
structure-of-arrays (one array per field) so the kernel streams memory at full bandwidth.
Each environment reads its airframe through `design_id`, so one launch holds many designs.
The kernels take named structs (built by hexdesign.sim.simulator from the configs), and the state
and output structs come from the field tables of hexdesign.sim.state.
"""

from __future__ import annotations

from typing import NamedTuple

import warp as wp

from hexdesign.sim.state import END_DISTANCE, END_NON_FINITE, END_TILT, END_TIME_LIMIT, N_DR_SCALES, OBS_DIM, OUTPUT_FIELDS, STATE_FIELDS, make_struct

# No gradients are taken through the simulator.
wp.set_module_options({"enable_backward": False})

MOTOR_FIRST_ORDER = 0
MOTOR_SECOND_ORDER = 1
# first-order lag discretisations (hexdesign.sim.motor_model.lag_decay)
LAG_EXACT = 0
LAG_DISCRETE_EULER = 1
LAG_DISCRETE_RK4 = 2

vec5 = wp.types.vector(length=N_DR_SCALES, dtype=float)

EnvState = make_struct("EnvState", STATE_FIELDS, "Per-environment state, one array per field (hexdesign.sim.state.STATE_FIELDS).")
StepOutputs = make_struct("StepOutputs", OUTPUT_FIELDS, "What a step writes for the trainer (hexdesign.sim.state.OUTPUT_FIELDS).")


@wp.struct
class Airframes:
    """Per-design airframe parameters (D designs, M motors); each environment reads its own through design_id."""

    design_id: wp.array(dtype=wp.int32)  # (N,)
    motor_pos: wp.array2d(dtype=wp.vec3)  # relative to the centre of mass, body frame
    motor_axis: wp.array2d(dtype=wp.vec3)
    motor_spin: wp.array2d(dtype=float)
    mass: wp.array(dtype=float)
    inertia: wp.array(dtype=wp.mat33)
    inertia_inv: wp.array(dtype=wp.mat33)
    k_f: wp.array(dtype=float)
    c_q: wp.array(dtype=float)
    n_min: wp.array(dtype=float)
    n_max: wp.array(dtype=float)


@wp.struct
class MotorParams:
    """The shared rotor-speed model (conf/motor)."""

    kind: int  # MOTOR_*
    decay_up: float  # exp(-dt / tau_up) or its discretisation: the first-order step, computed once on the host
    decay_down: float
    wn: float
    zeta: float
    rate_limit: float


@wp.struct
class RewardWeights:
    """The reward's weights and free margins (task.reward, hexdesign.sim.config.RewardConfig)."""

    progress: float
    path: float
    no_progress: float
    no_progress_margin: float
    body_rate: float
    body_rate_free: float
    tilt: float
    tilt_free: float
    heading: float
    crash: float
    gates: float


@wp.struct
class SimOptions:
    """Options beyond the paper's model (hexdesign/conf/sim, hexdesign/conf/motor). Each is a uniform branch that is skipped
    when off, so the common path reads and writes nothing more."""

    dt: float  # physics and control step
    max_rate: float  # body-rate magnitude clamp
    lag: int  # LAG_*: first-order discretisation, used in-kernel only with randomized time constants
    tau_up: float
    tau_down: float
    reset_uniform_thrust: int
    lin_damp: float  # velocity multiplier per step max(0, 1 - dt c); 1: off
    ang_damp: float
    drag: int
    drag_lin: wp.vec3
    drag_quad: wp.vec3
    drag_ang_lin: wp.vec3
    drag_ang_quad: wp.vec3
    dist_p: float  # 0: off
    dist_force: wp.vec3
    dist_torque: wp.vec3
    noise: int
    noise_gate: float
    noise_att: float
    noise_vel: float
    noise_rate: float
    latency_slots: int  # ring-buffer slots (largest latency + 1); 1: no latency
    latency_base: int
    dr_scales: int
    dr_lo: vec5
    dr_hi: vec5
    dr_lat_lo: int
    dr_lat_hi: int


@wp.struct
class InitRanges:
    """The paper's initial-state ranges."""

    lo: wp.vec3
    hi: wp.vec3
    yaw: float
    vel: float
    rate: float


@wp.struct
class GateSampler:
    """The task's next-gate distribution (tasks A and B are parameter choices)."""

    spacing: float
    lat_lo: float
    lat_hi: float
    ver_lo: float
    ver_hi: float
    jump_p: float
    jlat_lo: float
    jlat_hi: float
    jver_lo: float
    jver_hi: float


@wp.struct
class TaskParams:
    """The task's gates, episode, crash rules and initial-state ranges (conf/task)."""

    gate_half: float
    episode_steps: int
    crash_tilt_cos: float
    c_crash_min: float
    gates: GateSampler
    init: InitRanges


@wp.func
def quat_rotate_exp(q: wp.quat, w: wp.vec3, dt: float):
    """q <- q * exp(w dt / 2): exact integration of a constant body rate over dt."""
    angle = wp.length(w) * dt
    if angle < 1.0e-9:
        return q
    axis = w / wp.length(w)
    return wp.normalize(q * wp.quat_from_axis_angle(axis, angle))


@wp.func
def sample_gate_offset(rng: wp.uint32, g: GateSampler):
    """Next gate relative to the previous one (tasks A and B are parameter choices); returns the advanced rng."""
    dy = wp.randf(rng, g.lat_lo, g.lat_hi)
    dz = wp.randf(rng, g.ver_lo, g.ver_hi)
    u = wp.randf(rng)
    jy = wp.randf(rng, g.jlat_lo, g.jlat_hi)
    sgn = wp.randf(rng)
    jz = wp.randf(rng, g.jver_lo, g.jver_hi)
    if u < g.jump_p:
        if sgn < 0.5:
            jy = -jy
        dy = dy + jy
        dz = dz + jz
    return wp.vec3(g.spacing, dy, dz), rng


@wp.func
def initial_state(rng: wp.uint32, r: InitRanges):
    """The paper's initial-state ranges: level attitude, random yaw, small velocity and rates."""
    p = wp.vec3(wp.randf(rng, r.lo[0], r.hi[0]), wp.randf(rng, r.lo[1], r.hi[1]), wp.randf(rng, r.lo[2], r.hi[2]))
    q = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), wp.randf(rng, -r.yaw, r.yaw))
    v = wp.vec3(wp.randf(rng, -r.vel, r.vel), wp.randf(rng, -r.vel, r.vel), wp.randf(rng, -r.vel, r.vel))
    w = wp.vec3(wp.randf(rng, -r.rate, r.rate), wp.randf(rng, -r.rate, r.rate), wp.randf(rng, -r.rate, r.rate))
    return p, q, v, w, rng


@wp.func
def lag_decay(dt: float, tau: float, lag: int):
    """Per-step decay of the first-order lag (hexdesign.sim.motor_model.lag_decay)."""
    if lag == LAG_EXACT:
        return wp.exp(-dt / tau)
    h = dt / (dt + tau)
    if lag == LAG_DISCRETE_EULER:
        return 1.0 - h
    return 1.0 - h * (1.0 - h * (0.5 - h * (1.0 / 6.0 - h / 24.0)))


@wp.func
def first_order_step(n: float, cmd: float, decay_up: float, decay_down: float):
    """One step of the first-order rotor lag toward cmd (decay per step: up when speeding up, else down)."""
    decay = decay_down
    if cmd > n:
        decay = decay_up
    return cmd + (n - cmd) * decay


@wp.func
def start_motors(st: EnvState, i: int, lo: float, hi: float, opt: SimOptions, rng: wp.uint32, n_motors: int):
    """An episode's motor state and per-episode draws: domain-randomization scales, latency, rotor speeds
    (n_min, or thrust uniform in [T_min, T_max]) and a ring buffer filled with the action that holds them."""
    if opt.dr_scales != 0:
        for j in range(N_DR_SCALES):
            st.dr_scale[j, i] = wp.randf(rng, opt.dr_lo[j], opt.dr_hi[j])
    if opt.latency_slots > 1:
        extra = opt.dr_lat_lo
        if opt.dr_lat_hi > opt.dr_lat_lo:
            extra = wp.min(opt.dr_lat_lo + int(wp.randf(rng) * float(opt.dr_lat_hi - opt.dr_lat_lo + 1)), opt.dr_lat_hi)
        st.latency[i] = opt.latency_base + extra
        st.act_head[i] = 0
    for k in range(n_motors):
        n = lo
        if opt.reset_uniform_thrust != 0:
            n = wp.sqrt(lo * lo + wp.randf(rng) * (hi * hi - lo * lo))
        st.speed[k, i] = n
        st.speed_rate[k, i] = 0.0
        if opt.latency_slots > 1:
            hold = 2.0 * (n - lo) / (hi - lo) - 1.0
            for j in range(opt.latency_slots):
                st.act_buf[j * n_motors + k, i] = hold
    return rng


@wp.func
def store_motion(st: EnvState, i: int, p: wp.vec3, q: wp.quat, v: wp.vec3, w: wp.vec3, step_no: int):
    st.pos[i] = p
    st.quat[i] = q
    st.vel[i] = v
    st.omega[i] = w
    st.steps[i] = step_no


@wp.func
def store_gates(st: EnvState, i: int, s: wp.vec3, s_prev: wp.vec3, n_cross: int, n_miss: int):
    st.gate[i] = s
    st.gate_prev[i] = s_prev
    st.crossed[i] = n_cross
    st.missed[i] = n_miss


@wp.func
def store_episode_state(st: EnvState, i: int, p: wp.vec3, q: wp.quat, v: wp.vec3, w: wp.vec3, s: wp.vec3, s_prev: wp.vec3,
                        best: float, step_no: int, n_cross: int, n_miss: int):
    store_motion(st, i, p, q, v, w, step_no)
    store_gates(st, i, s, s_prev, n_cross, n_miss)
    st.d_best[i] = best


@wp.func
def observe(s: wp.vec3, p: wp.vec3, q: wp.quat, v: wp.vec3, w: wp.vec3):
    """15-D observation: gate - position (world), first two columns of R, world velocity, body rates."""
    R = wp.quat_to_matrix(q)
    rel = s - p
    return wp.vector(rel[0], rel[1], rel[2], R[0, 0], R[1, 0], R[2, 0], R[0, 1], R[1, 1], R[2, 1], v[0], v[1], v[2], w[0], w[1], w[2],
                     length=15, dtype=float)


@wp.func
def observe_noisy(s: wp.vec3, p: wp.vec3, q: wp.quat, v: wp.vec3, w: wp.vec3, opt: SimOptions, rng: wp.uint32):
    """observe() with Gaussian noise per group; the attitude seen is q * exp(delta / 2), delta ~ N(0, sigma^2 I)."""
    delta = opt.noise_att * wp.vec3(wp.randn(rng), wp.randn(rng), wp.randn(rng))
    angle = wp.length(delta)
    qn = q
    if angle > 0.0:
        qn = q * wp.quat_from_axis_angle(delta / angle, angle)
    sn = s + opt.noise_gate * wp.vec3(wp.randn(rng), wp.randn(rng), wp.randn(rng))
    vn = v + opt.noise_vel * wp.vec3(wp.randn(rng), wp.randn(rng), wp.randn(rng))
    wn = w + opt.noise_rate * wp.vec3(wp.randn(rng), wp.randn(rng), wp.randn(rng))
    return observe(sn, p, qn, vn, wn), rng


@wp.func
def observe_with(s: wp.vec3, p: wp.vec3, q: wp.quat, v: wp.vec3, w: wp.vec3, opt: SimOptions, st: EnvState, i: int):
    """The observation the policy sees: exact, or with sim.obs_noise (advancing the environment's random stream)."""
    if opt.noise != 0:
        o, rng = observe_noisy(s, p, q, v, w, opt, st.rng_state[i])
        st.rng_state[i] = rng
        return o
    return observe(s, p, q, v, w)


class KernelFeatures(NamedTuple):
    """Which optional paths a step kernel is compiled with. A path compiled out costs nothing; one compiled in
    still checks its option at run time, so GENERIC (everything in) steps exactly as a specialised kernel.
    Specialising keeps the common path's code (and registers) what the paper's model needs."""

    second_order: bool = False  # the second-order rotor model (else first order)
    randomization: bool = False  # per-episode scales of the airframe and motor time constants
    latency: bool = False  # the action ring buffer
    drag: bool = False
    disturbance: bool = False
    obs_noise: bool = False
    damping: bool = False

    @staticmethod
    def of(motor: MotorParams, opt: SimOptions) -> KernelFeatures:
        """The paths the options switched on (the reset kernel keeps every path: it runs once per episode)."""
        return KernelFeatures(second_order=motor.kind != MOTOR_FIRST_ORDER, randomization=opt.dr_scales != 0,
                              latency=opt.latency_slots > 1, drag=opt.drag != 0, disturbance=opt.dist_p > 0.0,
                              obs_noise=opt.noise != 0, damping=opt.lin_damp != 1.0 or opt.ang_damp != 1.0)


GENERIC = KernelFeatures(*([True] * len(KernelFeatures._fields)))


def _make_step_kernel(n_motors: int, fast_math: bool, feat: KernelFeatures):
    @wp.func
    def observe_as_configured(s: wp.vec3, p: wp.vec3, q: wp.quat, v: wp.vec3, w: wp.vec3, opt: SimOptions, st: EnvState, i: int):
        if wp.static(feat.obs_noise):
            return observe_with(s, p, q, v, w, opt, st, i)
        return observe(s, p, q, v, w)

    @wp.kernel(module="unique", module_options={"enable_backward": False, "fast_math": fast_math})
    def step_kernel(
        af: Airframes,
        motor: MotorParams,
        task: TaskParams,
        weights: RewardWeights,
        opt: SimOptions,
        curriculum: wp.array(dtype=float),  # [c], a device scalar so CUDA graphs stay valid as c changes
        actions: wp.array2d(dtype=float),  # (M, N)
        st: EnvState,  # read and written
        out: StepOutputs,
    ):
        i = wp.tid()
        d = af.design_id[i]
        c = curriculum[0]
        # per-environment arrays with a motor or observation index are stored (K, N): coalesced loads

        p0 = st.pos[i]
        q = st.quat[i]
        v = st.vel[i]
        w = st.omega[i]
        s = st.gate[i]

        # --- this episode's airframe: nominal, or scaled by domain randomization
        m_d = af.mass[d]
        J = af.inertia[d]
        Ji = af.inertia_inv[d]
        kf = af.k_f[d]
        cq = af.c_q[d]
        dec_up = motor.decay_up
        dec_down = motor.decay_down
        wn_d = motor.wn
        if wp.static(feat.randomization):
            if opt.dr_scales != 0:
                m_d = m_d * st.dr_scale[0, i]
                J = J * st.dr_scale[1, i]
                Ji = Ji / st.dr_scale[1, i]
                kf = kf * st.dr_scale[2, i]
                cq = cq * st.dr_scale[3, i]
                dec_up = lag_decay(opt.dt, opt.tau_up * st.dr_scale[4, i], opt.lag)
                dec_down = lag_decay(opt.dt, opt.tau_down * st.dr_scale[4, i], opt.lag)
                wn_d = motor.wn / st.dr_scale[4, i]  # the second-order model's time scale 1/wn scales alike
        # action latency: write this action at head + 1 of the ring buffer, apply the one of `latency` steps ago
        slot_new = 0
        slot_old = 0
        if wp.static(feat.latency):
            if opt.latency_slots > 1:
                slot_new = (st.act_head[i] + 1) % opt.latency_slots
                slot_old = (slot_new - st.latency[i] + opt.latency_slots) % opt.latency_slots
                st.act_head[i] = slot_new

        # --- motors and wrench (body frame, about the centre of mass)
        force = wp.vec3(0.0)
        torque = wp.vec3(0.0)
        lo = af.n_min[d]
        hi = af.n_max[d]
        for k in range(wp.static(n_motors)):  # unrolled: the motor count is a compile-time constant
            a = wp.clamp(actions[k, i], -1.0, 1.0)
            if wp.static(feat.latency):
                if opt.latency_slots > 1:
                    st.act_buf[slot_new * n_motors + k, i] = a
                    a = st.act_buf[slot_old * n_motors + k, i]
            cmd = lo + 0.5 * (a + 1.0) * (hi - lo)
            n = st.speed[k, i]
            if wp.static(not feat.second_order):
                n = first_order_step(n, cmd, dec_up, dec_down)
            elif motor.kind == MOTOR_FIRST_ORDER:
                n = first_order_step(n, cmd, dec_up, dec_down)
            else:
                nd = st.speed_rate[k, i]
                ndd = wn_d * wn_d * (cmd - n) - 2.0 * motor.zeta * wn_d * nd
                nd = wp.clamp(nd + opt.dt * ndd, -motor.rate_limit, motor.rate_limit)
                n = n + opt.dt * nd
                if n < lo or n > hi:
                    nd = 0.0
                st.speed_rate[k, i] = nd
            n = wp.clamp(n, lo, hi)
            st.speed[k, i] = n
            thrust = kf * n * n
            u = af.motor_axis[d, k]
            f = thrust * u
            force = force + f
            torque = torque + wp.cross(af.motor_pos[d, k], f) - (af.motor_spin[d, k] * cq * thrust) * u

        # --- drag along the body axes and random pushes (body frame)
        if wp.static(feat.drag):
            if opt.drag != 0:
                vb = wp.quat_rotate_inv(q, v)
                force = force - wp.cw_mul(opt.drag_lin, vb) \
                    - wp.cw_mul(opt.drag_quad, wp.cw_mul(wp.vec3(wp.abs(vb[0]), wp.abs(vb[1]), wp.abs(vb[2])), vb))
                torque = torque - wp.cw_mul(opt.drag_ang_lin, w) \
                    - wp.cw_mul(opt.drag_ang_quad, wp.cw_mul(wp.vec3(wp.abs(w[0]), wp.abs(w[1]), wp.abs(w[2])), w))
        if wp.static(feat.disturbance):
            if opt.dist_p > 0.0:
                rng_d = st.rng_state[i]
                push_f = wp.vec3(0.0)
                push_t = wp.vec3(0.0)
                if wp.randf(rng_d) < opt.dist_p:
                    push_f = wp.cw_mul(opt.dist_force, wp.vec3(wp.randf(rng_d, -1.0, 1.0), wp.randf(rng_d, -1.0, 1.0), wp.randf(rng_d, -1.0, 1.0)))
                    push_t = wp.cw_mul(opt.dist_torque, wp.vec3(wp.randf(rng_d, -1.0, 1.0), wp.randf(rng_d, -1.0, 1.0), wp.randf(rng_d, -1.0, 1.0)))
                st.rng_state[i] = rng_d
                force = force + push_f
                torque = torque + push_t
                for j in range(3):
                    out.disturbance[j, i] = push_f[j]
                    out.disturbance[3 + j, i] = push_t[j]

        # --- rigid body: midpoint rule for the body rates (the gyroscopic term makes explicit Euler
        # gain energy), semi-implicit Euler for translation, exact rotation for the new body rate;
        # PhysX-style damping of both velocities after the step's forces, before the rate clamp
        w_half = w + (0.5 * opt.dt) * (Ji * (torque - wp.cross(w, J * w)))
        w = w + opt.dt * (Ji * (torque - wp.cross(w_half, J * w_half)))
        if wp.static(feat.damping):
            if opt.ang_damp != 1.0:
                w = w * opt.ang_damp
        rate = wp.length(w)
        if rate > opt.max_rate:
            w = w * (opt.max_rate / rate)
        acc = wp.quat_rotate(q, force) / m_d + wp.vec3(0.0, 0.0, -9.81)
        v = v + opt.dt * acc
        if wp.static(feat.damping):
            if opt.lin_damp != 1.0:
                v = v * opt.lin_damp
        p = p0 + opt.dt * v
        q = quat_rotate_exp(q, w, opt.dt)

        # --- gates: plane x = s.x crossed this step, inside or outside the square
        ev_cross = 0.0
        ev_miss = 0.0
        s_prev = st.gate_prev[i]
        d_best_old = st.d_best[i]
        d_best = d_best_old
        d_prev = wp.length(p0 - s)
        if p0[0] < s[0] and p[0] >= s[0]:
            t = (s[0] - p0[0]) / (p[0] - p0[0])
            hit = p0 + t * (p - p0)
            if wp.abs(hit[1] - s[1]) <= task.gate_half and wp.abs(hit[2] - s[2]) <= task.gate_half:
                ev_cross = 1.0
            else:
                ev_miss = 1.0
            s_prev = s
            offset, rng = sample_gate_offset(st.rng_state[i], task.gates)
            s = s + offset
            st.rng_state[i] = rng
            d_prev = wp.length(p0 - s)
            d_best = d_prev
        n_cross = st.crossed[i] + int(ev_cross)
        n_miss = st.missed[i] + int(ev_miss)

        # --- reward terms (paper §III-E, DESIGN.md §8)
        dist = wp.length(p - s)
        best = wp.min(d_best, dist)
        r_pos = (d_prev - dist) * (1.0 - c)

        # corridor swept by the gate square from s_prev to s, and the box holding both squares
        x_lo = wp.min(s_prev[0], s[0])
        x_hi = wp.max(s_prev[0], s[0])
        span = s[0] - s_prev[0]
        fr = 0.0
        if wp.abs(span) > 1.0e-9:
            fr = wp.clamp((p[0] - s_prev[0]) / span, 0.0, 1.0)
        cy = s_prev[1] + fr * (s[1] - s_prev[1])
        cz = s_prev[2] + fr * (s[2] - s_prev[2])
        gate_half = task.gate_half
        dy = wp.max(wp.abs(p[1] - cy) - gate_half, 0.0)
        dz = wp.max(wp.abs(p[2] - cz) - gate_half, 0.0)
        in_x = p[0] >= x_lo and p[0] <= x_hi
        out_box = (
            not in_x
            or p[1] < wp.min(s_prev[1], s[1]) - gate_half
            or p[1] > wp.max(s_prev[1], s[1]) + gate_half
            or p[2] < wp.min(s_prev[2], s[2]) - gate_half
            or p[2] > wp.max(s_prev[2], s[2]) + gate_half
        )
        p_path = 0.0
        if out_box:
            p_path = 1.0
        elif dy > 0.0 or dz > 0.0:
            ahead = s[0] - p[0]
            p_path = 1.0
            if ahead > 1.0e-9:
                p_path = wp.clamp(2.0 * wp.max(dy, dz) / ahead, 0.0, 1.0)

        R = wp.quat_to_matrix(q)
        cos_z = wp.clamp(R[2, 2], -1.0, 1.0)
        cos_y = wp.clamp(R[1, 1], -1.0, 1.0)
        alpha_z = wp.acos(cos_z)
        alpha_y = wp.acos(cos_y)

        crash_dist = dist > best + 0.5 + 2.0 * c
        crash_tilt = cos_z < task.crash_tilt_cos
        finite = wp.isfinite(p) and wp.isfinite(v) and wp.isfinite(w) and wp.isfinite(q)
        n_crash = 0.0
        if crash_dist or not finite:
            n_crash = n_crash + 1.0
        if crash_tilt:
            n_crash = n_crash + 1.0

        r = weights.progress * r_pos
        r = r - weights.path * wp.max(wp.abs(r_pos) * p_path, 0.0) * (1.0 - c)
        r = r - weights.no_progress * wp.max(dist - best - weights.no_progress_margin, 0.0)
        r = r - weights.body_rate * wp.max(wp.length(w) - weights.body_rate_free, 0.0)
        r = r - weights.tilt * wp.max(alpha_z - weights.tilt_free, 0.0) - weights.heading * alpha_y
        r = r - weights.crash * n_crash * wp.max(c, task.c_crash_min)
        inst = ev_cross - 10.0 * ev_miss  # task performance (paper §III-D), not a weight
        r = r + weights.gates * inst
        if not finite:
            r = -weights.crash * wp.max(c, task.c_crash_min)

        step_no = st.steps[i] + 1
        term = n_crash > 0.0
        trunc = (not term) and step_no >= task.episode_steps

        out.reward[i] = r
        out.gate_event[i] = inst
        out.terminated[i] = wp.uint8(0)
        out.truncated[i] = wp.uint8(0)
        if term:
            out.terminated[i] = wp.uint8(1)
        if trunc:
            out.truncated[i] = wp.uint8(1)

        # observation of the post-step state (kept in final_obs for bootstrapping when the episode ends)
        o = observe_as_configured(s, p, q, v, w, opt, st, i)

        if term or trunc:
            for j in range(OBS_DIM):
                out.final_obs[j, i] = o[j]
            out.ep_crossed[i] = float(n_cross)
            out.ep_missed[i] = float(n_miss)
            end = 0  # which rules ended it (hexdesign.sim.state.END_*), written only here: no traffic on the common path
            if trunc:
                end = end + END_TIME_LIMIT
            if crash_dist:
                end = end + END_DISTANCE
            if crash_tilt:
                end = end + END_TILT
            if not finite:
                end = end + END_NON_FINITE
            out.ep_end[i] = wp.uint8(end)
            # --- auto-reset: the paper's initial-state ranges; the first gate is at the world origin
            p, q, v, w, rng = initial_state(st.rng_state[i], task.init)
            st.rng_state[i] = start_motors(st, i, lo, hi, opt, rng, wp.static(n_motors))
            s = wp.vec3(0.0, 0.0, 0.0)
            s_prev = p
            best = wp.length(p - s)
            step_no = 0
            n_cross = 0
            n_miss = 0
            o = observe_as_configured(s, p, q, v, w, opt, st, i)

        for j in range(OBS_DIM):
            out.obs[j, i] = o[j]
        # gates and counters change only at a gate event or a reset: store them only then (less traffic)
        store_motion(st, i, p, q, v, w, step_no)
        if ev_cross + ev_miss > 0.0 or term or trunc:
            store_gates(st, i, s, s_prev, n_cross, n_miss)
        if best != d_best_old:
            st.d_best[i] = best

    return step_kernel


_STEP_KERNELS: dict = {}


def step_kernel_for(n_motors: int, fast_math: bool = False, features: KernelFeatures = GENERIC):
    """The fused step kernel specialised (and unrolled) for a motor count and the optional paths it needs;
    compiled once per variant. fast_math selects CUDA's approximate math (no effect on CPU builds)."""
    key = (n_motors, fast_math, features)
    if key not in _STEP_KERNELS:
        _STEP_KERNELS[key] = _make_step_kernel(n_motors, fast_math, features)
    return _STEP_KERNELS[key]


@wp.kernel
def reset_kernel(seed: int, af: Airframes, task: TaskParams, opt: SimOptions, st: EnvState, out: StepOutputs):
    """Start every environment's first episode; seeds each environment's own random stream."""
    i = wp.tid()
    p, q, v, w, rng = initial_state(wp.rand_init(seed, i), task.init)
    d = af.design_id[i]
    st.rng_state[i] = start_motors(st, i, af.n_min[d], af.n_max[d], opt, rng, st.speed.shape[0])
    s = wp.vec3(0.0, 0.0, 0.0)
    store_episode_state(st, i, p, q, v, w, s, p, wp.length(p - s), 0, 0, 0)
    o = observe_with(s, p, q, v, w, opt, st, i)
    for j in range(OBS_DIM):
        out.obs[j, i] = o[j]


@wp.kernel
def gate_offsets_kernel(seed: int, gates: GateSampler, out: wp.array(dtype=wp.vec3)):
    """Draws of the task's gate-offset distribution, exactly as the step kernel samples it."""
    i = wp.tid()
    offset, rng = sample_gate_offset(wp.rand_init(seed, i), gates)
    out[i] = offset
