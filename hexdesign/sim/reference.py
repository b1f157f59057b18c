"""The same control step written with array operations: float64 NumPy for the tests, torch tensors
for the "plain torch eager" side of the benchmark. Written once, independent of the warp kernel.

State and outputs are dicts of arrays with the Simulator's field names; random draws come from
`rand(n, k)` (uniform [0,1)), so a caller can feed any generator.
"""

from __future__ import annotations

import math

from array_api_compat import array_namespace
from array_api_compat import device as device_of

from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.motor_model import motor_step
from hexdesign.sim.state import END_DISTANCE, END_NON_FINITE, END_TILT, END_TIME_LIMIT


def _quat_mul(xp, a, b):
    ax, ay, az, aw = (a[..., i] for i in range(4))
    bx, by, bz, bw = (b[..., i] for i in range(4))
    return xp.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def quat_to_matrix(xp, q):
    x, y, z, w = (q[..., i] for i in range(4))
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return xp.stack([xp.stack(r, axis=-1) for r in rows], axis=-2)


def _norm(xp, v):
    return xp.sqrt(xp.sum(v * v, axis=-1))


def _matvec(xp, m, v):
    return xp.sum(m * v[..., None, :], axis=-1)


def _cross(xp, a, b):
    return xp.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _uniform(rand, lo, hi, *shape):
    return lo + (hi - lo) * rand(*shape)


def observe(xp, gate, pos, quat, vel, omega):
    r = quat_to_matrix(xp, quat)
    return xp.concat([gate - pos, r[:, :, 0], r[:, :, 1], vel, omega], axis=-1)


def initial_state(xp, rand, n, task: TaskConfig, like):
    lo = xp.asarray([task.init_x_m[0], task.init_y_m[0], task.init_z_m[0]], dtype=like.dtype, device=device_of(like))
    hi = xp.asarray([task.init_x_m[1], task.init_y_m[1], task.init_z_m[1]], dtype=like.dtype, device=device_of(like))
    pos = lo + (hi - lo) * rand(n, 3)
    yaw = _uniform(rand, -math.radians(task.init_yaw_deg), math.radians(task.init_yaw_deg), n)
    z = xp.zeros_like(yaw)
    quat = xp.stack([z, z, xp.sin(0.5 * yaw), xp.cos(0.5 * yaw)], axis=-1)
    vel = _uniform(rand, -task.init_speed_mps, task.init_speed_mps, n, 3)
    w = math.radians(task.init_rate_deg_s)
    omega = _uniform(rand, -w, w, n, 3)
    return pos, quat, vel, omega


def _normal(xp, rand, *shape):
    """Standard normal draws from uniform ones (Box-Muller)."""
    u = rand(2, *shape)
    return xp.sqrt(-2.0 * xp.log(1.0 - u[0])) * xp.cos(2.0 * math.pi * u[1])


def noisy_observe(xp, rand, gate, pos, quat, vel, omega, noise):
    """observe() with sim.obs_noise: Gaussian noise per group; the attitude seen is q * exp(delta / 2)
    with delta ~ N(0, sigma^2 I) in the body frame."""
    n = pos.shape[0]
    if noise.attitude_rad > 0:
        delta = noise.attitude_rad * _normal(xp, rand, n, 3)
        angle = _norm(xp, delta)
        axis = delta / xp.maximum(angle, 1e-30)[:, None]
        dq = xp.concat([axis * xp.sin(0.5 * angle)[:, None], xp.cos(0.5 * angle)[:, None]], axis=-1)
        quat = _quat_mul(xp, quat, dq)
    sigma = [noise.gate_m] * 3 + [0.0] * 6 + [noise.vel_mps] * 3 + [noise.rate_rad_s] * 3
    sig = xp.asarray(sigma, dtype=pos.dtype, device=device_of(pos))
    return observe(xp, gate, pos, quat, vel, omega) + sig * _normal(xp, rand, n, 15)


def _any_noise(noise) -> bool:
    return any(getattr(noise, k) > 0 for k in ("gate_m", "attitude_rad", "vel_mps", "rate_rad_s"))


def reset_extras(xp, rand, n, m, lo, hi, motor: MotorConfig, sim: SimConfig, like):
    """What an episode start draws besides the initial state: domain-randomization scales (N, 5: mass,
    inertia, k_f, c_q, motor tau), the episode's latency, rotor speeds (N, M) and the action that holds them.
    lo, hi: (N, 1) speed limits."""
    r = sim.randomization
    dev = device_of(like)
    if r.scales_on:
        lo_s = xp.asarray([getattr(r, k)[0] for k in r.SCALES], dtype=like.dtype, device=dev)
        hi_s = xp.asarray([getattr(r, k)[1] for k in r.SCALES], dtype=like.dtype, device=dev)
        scale = lo_s + (hi_s - lo_s) * rand(n, 5)
    else:
        scale = xp.ones((n, 5), dtype=like.dtype, device=dev)
    a, b = r.latency_extra_steps
    extra = xp.floor(a + (b - a + 1) * rand(n)) if b > a else xp.full((n,), float(a), dtype=like.dtype, device=dev)
    latency = sim.action_latency_steps + xp.astype(xp.minimum(extra, float(b)), xp.int64)
    lo_m, hi_m = lo * xp.ones((n, m), dtype=like.dtype, device=dev), hi * xp.ones((n, m), dtype=like.dtype, device=dev)
    if motor.reset == "uniform_thrust":  # thrust k_f n^2 uniform in [k_f lo^2, k_f hi^2]
        speed = xp.sqrt(lo_m * lo_m + rand(n, m) * (hi_m * hi_m - lo_m * lo_m))
    else:
        speed = lo_m
    hold = 2.0 * (speed - lo_m) / (hi_m - lo_m) - 1.0
    return scale, latency, speed, hold


def step(state: dict, params: dict, actions, task: TaskConfig, motor: MotorConfig, sim: SimConfig, c: float, rand, draws: dict | None = None):
    """One control step for all environments; returns (new_state, outputs).

    draws may hold the kernel's own random draws to replay them: "disturbance" (N, 6), the body-frame
    force and torque applied this step. Options that are off draw nothing."""
    xp = array_namespace(actions)
    did = state["design_id"]
    g = {k: v[did] for k, v in params.items()}  # per-environment airframe parameters
    dt = sim.dt_s
    n_env = actions.shape[0]
    dev = device_of(actions)
    lo, hi = g["n_min"][:, None], g["n_max"][:, None]
    a = xp.clip(actions, -1.0, 1.0)
    cap = sim.latency_slots
    if cap > 1:  # ring buffer: write this action at head + 1, apply the one written latency steps ago
        slots = xp.arange(cap, device=dev)[None, :]
        head = (state["act_head"] + 1) % cap
        buf = xp.where((slots == head[:, None])[..., None], a[:, None, :], state["act_buf"])
        read = (head - state["latency"]) % cap
        a = xp.sum(xp.where((slots == read[:, None])[..., None], buf, 0.0), axis=1)
    dr = sim.randomization.scales_on
    scale = state["dr_scale"] if dr else None
    mass, J, Ji, k_f, c_q = g["mass"], g["inertia"], g["inertia_inv"], g["k_f"], g["c_q"]
    if dr:
        mass, k_f, c_q = mass * scale[:, 0], k_f * scale[:, 2], c_q * scale[:, 3]
        J, Ji = J * scale[:, 1, None, None], Ji / scale[:, 1, None, None]
    cmd = lo + 0.5 * (a + 1.0) * (hi - lo)
    n, nd = motor_step(state["speed"], state["speed_rate"], cmd, lo, hi, motor, dt, tau_scale=scale[:, 4:5] if dr else None)
    thrust = k_f[:, None] * n * n
    f = thrust[..., None] * g["motor_axis"]
    force = xp.sum(f, axis=1)
    torque = xp.sum(_cross(xp, g["motor_pos"], f) - (g["motor_spin"] * c_q[:, None] * thrust)[..., None] * g["motor_axis"], axis=1)

    q, v, w, p0 = state["quat"], state["vel"], state["omega"], state["pos"]
    R0 = quat_to_matrix(xp, q)
    dg = sim.drag
    vec = lambda x: xp.asarray(list(x), dtype=force.dtype, device=dev)
    if any(any(x) for x in (dg.linear_n_s_per_m, dg.quadratic_n_s2_per_m2, dg.angular_linear_nm_s, dg.angular_quadratic_nm_s2)):
        vb = _matvec(xp, xp.permute_dims(R0, (0, 2, 1)), v)  # body-frame velocity
        force = force - (vec(dg.linear_n_s_per_m) * vb + vec(dg.quadratic_n_s2_per_m2) * xp.abs(vb) * vb)
        torque = torque - (vec(dg.angular_linear_nm_s) * w + vec(dg.angular_quadratic_nm_s2) * xp.abs(w) * w)
    ds = sim.disturbance
    disturbance = xp.zeros((n_env, 6), dtype=force.dtype, device=dev)
    if ds.probability > 0:
        if draws is not None and "disturbance" in draws:
            disturbance = draws["disturbance"]
        else:
            u = rand(n_env, 7)
            on = (u[:, :1] < ds.probability)
            disturbance = xp.where(on, (2.0 * u[:, 1:] - 1.0) * vec(list(ds.force_n) + list(ds.torque_nm)), 0.0)
        force, torque = force + disturbance[:, :3], torque + disturbance[:, 3:]

    w_half = w + 0.5 * dt * _matvec(xp, Ji, torque - _cross(xp, w, _matvec(xp, J, w)))
    w = w + dt * _matvec(xp, Ji, torque - _cross(xp, w_half, _matvec(xp, J, w_half)))
    if sim.damping.angular_per_s > 0:  # PhysX: w *= max(0, 1 - dt c), before its velocity clamp
        w = w * max(0.0, 1.0 - dt * sim.damping.angular_per_s)
    rate = _norm(xp, w)
    w = w * xp.where(rate > sim.max_body_rate_rad_s, sim.max_body_rate_rad_s / xp.maximum(rate, 1e-30), 1.0)[:, None]
    acc = _matvec(xp, R0, force) / mass[:, None]
    acc = acc + xp.asarray([0.0, 0.0, -9.81], dtype=acc.dtype, device=dev)
    v = v + dt * acc
    if sim.damping.linear_per_s > 0:
        v = v * max(0.0, 1.0 - dt * sim.damping.linear_per_s)
    p = p0 + dt * v
    angle = _norm(xp, w) * dt
    axis = w / xp.maximum(_norm(xp, w), 1e-30)[:, None]
    dq = xp.concat([axis * xp.sin(0.5 * angle)[:, None], xp.cos(0.5 * angle)[:, None]], axis=-1)
    q_new = _quat_mul(xp, q, dq)
    q_new = q_new / _norm(xp, q_new)[:, None]
    q = xp.where((angle < 1e-9)[:, None], q, q_new)

    # gates
    s, s_prev, best0 = state["gate"], state["gate_prev"], state["d_best"]
    half = 0.5 * task.gate_size_m
    through = (p0[:, 0] < s[:, 0]) & (p[:, 0] >= s[:, 0])
    t = (s[:, 0] - p0[:, 0]) / xp.where(through, p[:, 0] - p0[:, 0], 1.0)
    hit = p0 + t[:, None] * (p - p0)
    inside = (xp.abs(hit[:, 1] - s[:, 1]) <= half) & (xp.abs(hit[:, 2] - s[:, 2]) <= half)
    ev_cross = xp.astype(through & inside, p.dtype)
    ev_miss = xp.astype(through & ~inside, p.dtype)
    u = rand(n_env, 6)
    dy = task.lateral_m[0] + (task.lateral_m[1] - task.lateral_m[0]) * u[:, 0]
    dz = task.vertical_m[0] + (task.vertical_m[1] - task.vertical_m[0]) * u[:, 1]
    jy = task.jump_lateral_m[0] + (task.jump_lateral_m[1] - task.jump_lateral_m[0]) * u[:, 3]
    jy = xp.where(u[:, 4] < 0.5, -jy, jy)
    jz = task.jump_vertical_m[0] + (task.jump_vertical_m[1] - task.jump_vertical_m[0]) * u[:, 5]
    jump = u[:, 2] < task.jump_probability
    offset = xp.stack([xp.full_like(dy, task.gate_spacing_m), dy + xp.where(jump, jy, 0.0), dz + xp.where(jump, jz, 0.0)], axis=-1)
    s_prev = xp.where(through[:, None], s, s_prev)
    s = xp.where(through[:, None], s + offset, s)
    d_prev = _norm(xp, p0 - s)
    best0 = xp.where(through, d_prev, best0)
    n_cross = state["crossed"] + xp.astype(ev_cross, state["crossed"].dtype)
    n_miss = state["missed"] + xp.astype(ev_miss, state["missed"].dtype)

    dist = _norm(xp, p - s)
    best = xp.minimum(best0, dist)
    r_pos = (d_prev - dist) * (1.0 - c)
    span = s[:, 0] - s_prev[:, 0]
    ok = xp.abs(span) > 1e-9
    fr = xp.where(ok, xp.clip((p[:, 0] - s_prev[:, 0]) / xp.where(ok, span, 1.0), 0.0, 1.0), 0.0)
    centre = s_prev + fr[:, None] * (s - s_prev)
    dyz = xp.maximum(xp.abs(p[:, 1:] - centre[:, 1:]) - half, 0.0)
    excess = xp.max(dyz, axis=1)
    lo_box, hi_box = xp.minimum(s_prev, s), xp.maximum(s_prev, s)
    in_x = (p[:, 0] >= lo_box[:, 0]) & (p[:, 0] <= hi_box[:, 0])
    in_yz = xp.all((p[:, 1:] >= lo_box[:, 1:] - half) & (p[:, 1:] <= hi_box[:, 1:] + half), axis=1)
    ahead = s[:, 0] - p[:, 0]
    ratio = xp.where(ahead > 1e-9, xp.clip(2.0 * excess / xp.where(ahead > 1e-9, ahead, 1.0), 0.0, 1.0), 1.0)
    p_path = xp.where(~(in_x & in_yz), 1.0, xp.where(excess > 0.0, ratio, 0.0))

    R = quat_to_matrix(xp, q)
    cos_z = xp.clip(R[:, 2, 2], -1.0, 1.0)
    alpha_z = xp.acos(cos_z)
    alpha_y = xp.acos(xp.clip(R[:, 1, 1], -1.0, 1.0))
    finite = xp.all(xp.isfinite(xp.concat([p, v, w, q], axis=-1)), axis=1)
    far = dist > best + 0.5 + 2.0 * c
    crash_dist = far | ~finite
    crash_tilt = cos_z < math.cos(math.radians(task.crash_tilt_deg))
    n_crash = xp.astype(crash_dist, p.dtype) + xp.astype(crash_tilt, p.dtype)
    crash_w = max(c, task.c_crash_min)
    inst = ev_cross - 10.0 * ev_miss  # task performance (paper §III-D), not a weight
    rw = task.reward
    r = (rw.progress * r_pos - rw.path * xp.maximum(xp.abs(r_pos) * p_path, 0.0) * (1.0 - c)
         - rw.no_progress * xp.maximum(dist - best - rw.no_progress_margin_m, 0.0)
         - rw.body_rate * xp.maximum(_norm(xp, w) - rw.body_rate_free_rad_s, 0.0)
         - rw.tilt * xp.maximum(alpha_z - math.radians(rw.tilt_free_deg), 0.0) - rw.heading * alpha_y
         - rw.crash * n_crash * crash_w + rw.gates * inst)
    r = xp.where(finite, r, -rw.crash * crash_w)

    steps = state["steps"] + 1
    term = n_crash > 0
    trunc = ~term & (steps >= int(round(task.episode_s / sim.dt_s)))
    done = term | trunc
    bit = lambda flag, value: xp.where(flag, value, 0)
    ep_end = bit(trunc, END_TIME_LIMIT) + bit(far, END_DISTANCE) + bit(crash_tilt, END_TILT) + bit(~finite, END_NON_FINITE)
    noise = sim.obs_noise if _any_noise(sim.obs_noise) else None
    see = (lambda *x: noisy_observe(xp, rand, *x, noise)) if noise else (lambda *x: observe(xp, *x))
    obs_final = see(s, p, q, v, w)

    # auto-reset of finished environments
    rp, rq, rv, rw = initial_state(xp, rand, n_env, task, p)
    sel = done[:, None]
    p, q, v, w = xp.where(sel, rp, p), xp.where(sel, rq, q), xp.where(sel, rv, v), xp.where(sel, rw, w)
    s_prev = xp.where(sel, p, s_prev)
    s = xp.where(sel, xp.zeros_like(s), s)
    best = xp.where(done, _norm(xp, p - s), best)
    zero_i = xp.zeros_like(steps)
    r_scale, r_latency, r_speed, r_hold = reset_extras(xp, rand, n_env, n.shape[1], lo, hi, motor, sim, p)
    new = {
        "design_id": did, "pos": p, "quat": q, "vel": v, "omega": w,
        "speed": xp.where(sel, r_speed, n), "speed_rate": xp.where(sel, 0.0, nd),
        "gate": s, "gate_prev": s_prev, "d_best": best, "steps": xp.where(done, zero_i, steps),
        "crossed": xp.where(done, zero_i, n_cross), "missed": xp.where(done, zero_i, n_miss),
    }
    if "dr_scale" in state:
        new["dr_scale"] = xp.where(sel, r_scale, state["dr_scale"]) if sim.randomization.scales_on else state["dr_scale"]
        new["latency"] = xp.where(done, xp.astype(r_latency, state["latency"].dtype), state["latency"])
    if cap > 1:
        new["act_buf"] = xp.where(sel[..., None], r_hold[:, None, :], buf)
        new["act_head"] = xp.where(done, xp.zeros_like(head), head)
    elif "act_buf" in state:
        new["act_buf"], new["act_head"] = state["act_buf"], state["act_head"]
    out = {
        "obs": see(s, p, q, v, w), "final_obs": obs_final, "reward": r, "terminated": term, "truncated": trunc,
        "gate_event": inst, "ep_crossed": xp.astype(n_cross, p.dtype), "ep_missed": xp.astype(n_miss, p.dtype),
        "disturbance": disturbance, "ep_end": ep_end,
    }
    return new, out
