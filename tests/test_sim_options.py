"""The simulator's options (hexdesign/conf/sim, hexdesign/conf/motor): each against the float64 reference, and against an
analytic case where it has one; defaults leave the paper's model untouched (test_sim_reference.py)."""

import math
from dataclasses import replace

import numpy as np
import pytest
import torch
from scipy import stats
from scipy.spatial.transform import Rotation

from hexdesign.design.build import build_airframe
from hexdesign.errors import ConfigError
from hexdesign.sim import reference
from hexdesign.sim.config import DampingConfig, DisturbanceConfig, DragConfig, MotorConfig, ObsNoiseConfig, RandomizationConfig, SimConfig, TaskConfig
from hexdesign.sim.motor_model import lag_decay
from tests.simutil import make_sim, params64, random_airframe, snapshot
from tests.test_sim_physics import hover, still

DT = 0.01
DETERMINISTIC_GATES = dict(lateral_m=[0.1, 0.1], vertical_m=[-0.05, -0.05], jump_probability=0.0)
DR = RandomizationConfig(mass_scale=[0.8, 1.2], inertia_scale=[0.7, 1.3], k_f_scale=[0.9, 1.1], c_q_scale=[0.5, 1.5],
                         motor_tau_scale=[0.6, 1.6], latency_extra_steps=[0, 2])
OPTIONS = {
    "discrete_euler": ({"discretization": "discrete_euler"}, {}),
    "discrete_rk4": ({"discretization": "discrete_rk4", "tau_down_s": 0.03}, {}),
    "uniform_thrust_reset": ({"reset": "uniform_thrust"}, {}),
    "damping": ({}, {"damping": DampingConfig(linear_per_s=3.0, angular_per_s=5.0)}),
    "drag": ({}, {"drag": DragConfig([0.1, 0.2, 0.3], [0.05, 0.1, 0.02], [1e-3, 2e-3, 3e-3], [1e-4, 2e-4, 1e-4])}),
    "disturbance": ({}, {"disturbance": DisturbanceConfig(0.3, [0.75, 0.5, 0.6], [0.004, 0.003, 0.002])}),
    "obs_noise": ({}, {"obs_noise": ObsNoiseConfig(0.01, 0.02, 0.03, 0.04)}),
    "latency": ({}, {"action_latency_steps": 3}),
    "randomization": ({"reset": "uniform_thrust"}, {"action_latency_steps": 1, "randomization": DR}),
    "randomization_second_order": ({"kind": "second_order", "rate_limit_rps_per_s": 3000.0}, {"randomization": DR}),
    "all": ({"discretization": "discrete_rk4", "reset": "uniform_thrust"},
            {"max_body_rate_rad_s": 100.0, "action_latency_steps": 2, "damping": DampingConfig(0.5, 0.5),
             "drag": DragConfig([0.1, 0.1, 0.2], [0.05, 0.05, 0.1], [1e-3] * 3, [1e-4] * 3),
             "disturbance": DisturbanceConfig(0.2, [0.75] * 3, [0.004] * 3), "obs_noise": ObsNoiseConfig(0.001, 0.003, 0.002, 0.001),
             "randomization": DR}),
}


@pytest.fixture
def planar(design_of, constants):
    return build_airframe(design_of("planar"), constants).airframe


@pytest.mark.parametrize("name", list(OPTIONS))
def test_warp_step_with_option_matches_float64_reference(name):
    """Every option against the reference over 300 steps with episodes ending and gates crossed; the
    reference replays the kernel's random pushes and starts each step from the kernel's state (its
    per-episode scales, latencies and action buffers included)."""
    motor_kw, sim_kw = OPTIONS[name]
    rng = np.random.default_rng(1)
    afs = [random_airframe(rng, name=f"r{i}") for i in range(3)]
    task = TaskConfig(**DETERMINISTIC_GATES, gate_size_m=1.0)
    motor = MotorConfig(**motor_kw)
    sim = make_sim(afs, 48, task=task, motor=motor, sim=SimConfig(**sim_kw), seed=3)
    par = params64(sim)
    gen = torch.Generator().manual_seed(0)
    noisy = name in ("obs_noise", "all")
    checked = {"alive": 0, "done": 0, "gates": 0}
    for t in range(300):
        before = snapshot(sim)
        act = (0.1 * torch.ones(sim.num_envs, 6) + 0.6 * torch.randn(sim.num_envs, 6, generator=gen)).clamp(-1.2, 1.2)
        sim.step(act)
        ref, out = reference.step(before, par, act.double().numpy(), task, motor, sim.cfg, 0.0, rand=lambda *s: np.zeros(s),
                                  draws={"disturbance": sim.disturbance.double().numpy()})
        done = sim.done.numpy()
        alive = ~done & ~(out["terminated"] | out["truncated"])
        after = snapshot(sim)
        keys = ["pos", "quat", "vel", "omega", "speed", "gate", "d_best", "crossed", "missed", "dr_scale", "latency", "act_buf", "act_head"]
        for k in keys:
            np.testing.assert_allclose(after[k][alive], ref[k][alive], rtol=2e-4, atol=2e-4, err_msg=f"{k} at step {t}")
        if not noisy:
            np.testing.assert_allclose(sim.obs.numpy()[alive], out["obs"][alive], rtol=2e-4, atol=2e-4)
            np.testing.assert_allclose(sim.reward.numpy()[alive], out["reward"][alive], rtol=1e-3, atol=1e-3)
        np.testing.assert_array_equal(done, out["terminated"] | out["truncated"])
        checked["alive"] += alive.sum()
        checked["done"] += done.sum()
        checked["gates"] += (out["gate_event"] != 0).sum()
    assert checked["done"] > 10 and checked["gates"] > 10 and checked["alive"] > 20_000, checked


def test_kernel_and_reference_keep_the_same_pushes_within_their_ranges():
    cfg = SimConfig(disturbance=DisturbanceConfig(0.25, [0.75, 0.5, 0.25], [0.004, 0.002, 0.001]))
    rng = np.random.default_rng(0)
    sim = make_sim([random_airframe(rng)], 4096, sim=cfg)
    pushes = []
    for _ in range(20):
        sim.step(torch.zeros(sim.num_envs, 6))
        pushes.append(sim.disturbance.numpy().copy())
    g = np.random.default_rng(1)
    ref = reference.step(snapshot(sim), params64(sim), np.zeros((4096, 6)), sim.task, sim.motor, cfg, 0.0,
                         rand=lambda *s: g.random(s))[1]["disturbance"]
    limit = np.array([0.75, 0.5, 0.25, 0.004, 0.002, 0.001])
    for d in (np.concatenate(pushes), ref):
        on = np.any(d != 0, axis=1)
        assert on.mean() == pytest.approx(0.25, abs=0.02 if len(d) > 4096 else 0.03)
        assert np.all(np.abs(d) <= limit)
        u = d[on] / limit  # each component uniform on [-1, 1]: zero mean, variance 1/3
        np.testing.assert_allclose(u.mean(0), 0.0, atol=0.05)
        np.testing.assert_allclose(u.var(0), 1 / 3, atol=0.03)


@pytest.mark.parametrize("discretization", ["exact", "discrete_euler", "discrete_rk4"])
def test_first_order_lag_step_response_in_each_discrete_form(planar, discretization):
    """A full-thrust step from n_min: exact gives 1 - exp(-t/tau); Aerial Gym's discrete forms follow its
    mixing factor 1/(dt + tau) through one Euler or four RK4 stages per step (written out here)."""
    tau = 0.047
    sim = make_sim([planar], 1, motor=MotorConfig(tau_up_s=tau, tau_down_s=tau, discretization=discretization))
    still(sim, pos=(-0.8, 0.0, 0.0))
    sim.set_curriculum(100.0)
    lo, hi = planar.speed_min_rps, planar.speed_max_rps
    n, m = lo, 1.0 / (DT + tau)
    for k in range(1, 21):
        sim.step(torch.ones(1, 6))
        if discretization == "exact":
            n = hi + (lo - hi) * math.exp(-k * DT / tau)
        elif discretization == "discrete_euler":
            n = n + DT * m * (hi - n)
        else:
            k1 = m * (hi - n)
            k2 = m * (hi - (n + 0.5 * DT * k1))
            k3 = m * (hi - (n + 0.5 * DT * k2))
            k4 = m * (hi - (n + DT * k3))
            n = n + DT / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        np.testing.assert_allclose(sim.speed[0].numpy(), n, rtol=2e-6)
    # per step the exact lag closes 19 % of the gap, discrete Euler 18 %, discrete RK4 16 % (~ exp(-dt/(dt + tau)))
    assert lag_decay(DT, tau, "exact") < lag_decay(DT, tau, "discrete_euler") < lag_decay(DT, tau, "discrete_rk4")


def test_uniform_thrust_reset_draws_each_motors_thrust_uniformly(planar):
    sim = make_sim([planar], 20_000, motor=MotorConfig(reset="uniform_thrust"), sim=SimConfig(action_latency_steps=2))
    t_lo, t_hi = planar.k_f * planar.speed_min_rps**2, planar.k_f * planar.speed_max_rps**2
    thrust = planar.k_f * sim.speed.double().numpy() ** 2
    assert thrust.min() >= t_lo * (1 - 1e-6) and thrust.max() <= t_hi * (1 + 1e-6)
    for k in range(6):
        assert stats.kstest((thrust[:, k] - t_lo) / (t_hi - t_lo), "uniform").pvalue > 1e-3
    assert abs(np.corrcoef(thrust[:, 0], thrust[:, 1])[0, 1]) < 0.03  # motors drawn independently
    # the delayed actions of the first steps hold those speeds: no transient before the policy acts
    speed0 = sim.speed.clone()
    sim.set_curriculum(100.0)
    sim.step(torch.ones(sim.num_envs, 6))
    torch.testing.assert_close(sim.speed, speed0, rtol=1e-5, atol=1e-3)


def test_linear_and_angular_damping_decay_velocity_exponentially(planar):
    """No thrust and an isotropic inertia (no gyroscopic term): horizontal velocity and body rates only
    decay, by PhysX's max(0, 1 - dt c) per step, which is exp(-c t) to O(c^2 dt t)."""
    c_v, c_w = 2.0, 4.0
    body = replace(planar, k_f=0.0, inertia=np.eye(3) * 3e-3)
    sim = make_sim([body], 1, task=TaskConfig(crash_tilt_deg=180.0), sim=SimConfig(damping=DampingConfig(c_v, c_w)))
    still(sim, pos=(-0.8, 0.0, 0.0), vel=(1.5, -1.0, 0.0))
    sim.omega[:] = torch.tensor([2.0, -3.0, 1.0])
    sim.set_curriculum(1e3)
    for k in range(1, 51):
        sim.step(torch.zeros(1, 6))
        np.testing.assert_allclose(sim.vel[0, :2].numpy(), np.array([1.5, -1.0]) * (1 - DT * c_v) ** k, rtol=1e-5)
        np.testing.assert_allclose(sim.omega[0].numpy(), np.array([2.0, -3.0, 1.0]) * (1 - DT * c_w) ** k, rtol=1e-5)
        t = k * DT
        np.testing.assert_allclose(sim.vel[0, 0].item(), 1.5 * math.exp(-c_v * t), rtol=c_v**2 * DT * t)
    # vertical: free fall with damping tends to the terminal speed g (1 - dt c) / (dt c) ~ g / c
    v_z = 0.0
    for _ in range(50):
        v_z = (v_z - 9.81 * DT) * (1 - DT * c_v)
    assert v_z < -9.81 * DT * 50 * 0.5  # still falling...
    np.testing.assert_allclose(sim.vel[0, 2].item(), v_z, rtol=1e-5)  # ...exactly as the recursion says


def test_body_drag_acts_along_the_body_axes(planar):
    """Yawed by 90 degrees, world x is body -y: one step of motion at world velocity (2, 0, 0) feels the body-y
    drag -(c_lin v + c_quad |v| v) / m along world x; body rates feel their own drag torques."""
    drag = DragConfig([0.0, 0.3, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 2e-3], [0.0, 0.0, 1e-3])
    body = replace(planar, k_f=0.0, inertia=np.eye(3) * 3e-3)
    sim = make_sim([body], 1, task=TaskConfig(crash_tilt_deg=180.0), sim=SimConfig(drag=drag))
    still(sim, pos=(-0.8, 0.0, 0.0), vel=(2.0, 0.0, 0.0))
    sim.quat[:] = torch.tensor([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)])
    sim.omega[:] = torch.tensor([0.0, 0.0, 5.0])
    sim.set_curriculum(1e3)
    sim.step(torch.zeros(1, 6))
    a_x = -(0.3 * 2.0 + 0.1 * 2.0 * 2.0) / body.mass
    assert sim.vel[0, 0].item() == pytest.approx(2.0 + DT * a_x, rel=1e-6)
    assert sim.vel[0, 1].item() == pytest.approx(0.0, abs=1e-6)
    assert sim.omega[0, 2].item() == pytest.approx(5.0 - DT * (2e-3 * 5.0 + 1e-3 * 25.0) / 3e-3, rel=1e-5)


def test_action_latency_is_a_pure_delay_of_k_steps(planar):
    k = 3
    sims = [make_sim([planar], 2, sim=SimConfig(action_latency_steps=lat)) for lat in (0, k)]
    for s in sims:
        still(s, pos=(-0.8, 0.0, 0.0))
        s.set_curriculum(100.0)
    gen = torch.Generator().manual_seed(0)
    speeds = [[], []]
    for _ in range(40):
        act = torch.rand(2, 6, generator=gen) * 2 - 1
        for j, s in enumerate(sims):
            s.step(act)
            speeds[j].append(s.speed.clone())
    for t in range(40 - k):
        torch.testing.assert_close(speeds[1][t + k], speeds[0][t], rtol=0, atol=0)  # bitwise: the same arithmetic, k steps later
    for t in range(k):
        torch.testing.assert_close(speeds[1][t], torch.full((2, 6), planar.speed_min_rps), rtol=0, atol=1e-4)


def test_observation_noise_is_zero_mean_with_its_sigma_and_leaves_the_state_exact(planar):
    sigma = ObsNoiseConfig(gate_m=0.01, attitude_rad=0.02, vel_mps=0.03, rate_rad_s=0.04)
    task = TaskConfig(**DETERMINISTIC_GATES)
    noisy, clean = (make_sim([planar], 4096, task=task, sim=SimConfig(obs_noise=o), seed=2) for o in (sigma, ObsNoiseConfig()))
    act = hover(clean, planar)
    hover(noisy, planar)
    errs, rotvecs = [], []
    for _ in range(10):
        noisy.step(act)
        clean.step(act)
        live = ~(noisy.done | clean.done).numpy()
        torch.testing.assert_close(noisy.pos, clean.pos, rtol=0, atol=0)  # the noise never reaches the state
        exact = reference.observe(np, noisy.gate.double().numpy(), noisy.pos.double().numpy(), noisy.quat.double().numpy(),
                                  noisy.vel.double().numpy(), noisy.omega.double().numpy())
        errs.append((noisy.obs.double().numpy() - exact)[live])
        seen = noisy.obs.double().numpy()[live]
        c0, c1 = seen[:, 3:6], seen[:, 6:9]
        np.testing.assert_allclose(np.linalg.norm(c0, axis=1), 1.0, atol=1e-5)  # still a rotation
        np.testing.assert_allclose(np.sum(c0 * c1, axis=1), 0.0, atol=1e-5)
        r_seen = np.stack([c0, c1, np.cross(c0, c1)], axis=-1)
        r_true = reference.quat_to_matrix(np, noisy.quat.double().numpy()[live])
        rotvecs.append(Rotation.from_matrix(np.swapaxes(r_true, 1, 2) @ r_seen).as_rotvec())  # body-frame attitude error
    e = np.concatenate(errs)
    for cols, s in ((slice(0, 3), 0.01), (slice(9, 12), 0.03), (slice(12, 15), 0.04)):
        np.testing.assert_allclose(e[:, cols].mean(0), 0.0, atol=4 * s / math.sqrt(len(e)))
        np.testing.assert_allclose(e[:, cols].std(0), s, rtol=0.03)
    rv = np.concatenate(rotvecs)  # the attitude seen is off by N(0, sigma^2) about each body axis
    np.testing.assert_allclose(rv.mean(0), 0.0, atol=4 * 0.02 / math.sqrt(len(rv)))
    np.testing.assert_allclose(rv.std(0), 0.02, rtol=0.03)
    # the reference's own noise has the same statistics
    st = snapshot(noisy)
    g = np.random.default_rng(0)
    ref = reference.noisy_observe(np, lambda *s: g.random(s), st["gate"], st["pos"], st["quat"], st["vel"], st["omega"], sigma)
    d = ref - reference.observe(np, st["gate"], st["pos"], st["quat"], st["vel"], st["omega"])
    np.testing.assert_allclose(d[:, 9:12].std(0), 0.03, rtol=0.05)
    np.testing.assert_allclose(d[:, 3:9].std(0).mean(), e[:, 3:9].std(0).mean(), rtol=0.1)


def test_domain_randomization_draws_within_range_reproducibly_and_only_for_training(planar):
    cfg = SimConfig(action_latency_steps=1, randomization=DR)
    a = make_sim([planar], 4096, sim=cfg, seed=7)
    b = make_sim([planar], 4096, sim=cfg, seed=7)
    c = make_sim([planar], 4096, sim=cfg, seed=8)
    s = a.dr_scale.numpy()
    for j, name in enumerate(RandomizationConfig.SCALES):
        lo, hi = getattr(DR, name)
        assert s[:, j].min() >= lo and s[:, j].max() <= hi
        assert stats.kstest((s[:, j] - lo) / (hi - lo), "uniform").pvalue > 1e-3
    lat = a.latency.numpy()
    assert set(lat.tolist()) == {1, 2, 3}  # base 1 + U{0, 1, 2}
    assert np.all(np.abs(np.bincount(lat)[1:] / len(lat) - 1 / 3) < 0.03)
    torch.testing.assert_close(a.dr_scale, b.dr_scale, rtol=0, atol=0)
    assert not torch.equal(a.dr_scale, c.dr_scale)
    # redrawn at every episode start
    first = a.dr_scale.clone()
    a.steps.fill_(a.episode_steps - 1)
    a.step(torch.zeros(4096, 6))
    assert a.done.all() and (a.dr_scale != first).all()
    # nominal when off, and for measurement whatever the configuration says
    assert torch.equal(make_sim([planar], 64).dr_scale, torch.ones(64, 5))
    from hexdesign.sim.simulator import Simulator
    m = Simulator([planar], np.zeros(64, dtype=int), TaskConfig(), MotorConfig(), cfg, domain_randomization=False)
    assert torch.equal(m.dr_scale, torch.ones(64, 5)) and not m.cfg.randomization.enabled
    assert m.latency_slots == 2 and set(m.latency.tolist()) == {1}  # the configured latency itself stays


def test_evaluator_trains_with_randomization_and_measures_the_nominal_airframe(planar):
    from hexdesign.evaluation.config import EvaluationConfig
    from hexdesign.evaluation.halving import AirframeEvaluator
    from hexdesign.rl.config import PPOConfig

    ev = AirframeEvaluator(TaskConfig(), MotorConfig(), SimConfig(randomization=DR), PPOConfig(), EvaluationConfig())
    train = ev._sim([planar], 64, seed=0, training=True)
    measure = ev._sim([planar], 64, seed=0, training=False)
    assert train.cfg.randomization.enabled and (train.dr_scale != 1).any()
    assert torch.equal(measure.dr_scale, torch.ones(64, 5)) and not measure.cfg.randomization.enabled


@pytest.mark.parametrize("field,kw,msg", [
    ("motor.discretization", dict(motor=MotorConfig(discretization="rk5")), "rk5"),
    ("motor.reset", dict(motor=MotorConfig(reset="random")), "random"),
    ("sim.action_latency_steps", dict(sim=SimConfig(action_latency_steps=-1)), "-1"),
    ("sim.damping.linear_per_s", dict(sim=SimConfig(damping=DampingConfig(linear_per_s=-0.1))), "-0.1"),
    ("sim.drag.quadratic_n_s2_per_m2", dict(sim=SimConfig(drag=DragConfig(quadratic_n_s2_per_m2=[0.0, 1.0]))), "[0.0, 1.0]"),
    ("sim.disturbance.probability", dict(sim=SimConfig(disturbance=DisturbanceConfig(probability=1.5))), "1.5"),
    ("sim.disturbance.torque_nm", dict(sim=SimConfig(disturbance=DisturbanceConfig(torque_nm=[0.0, -1.0, 0.0]))), "-1.0"),
    ("sim.obs_noise.vel_mps", dict(sim=SimConfig(obs_noise=ObsNoiseConfig(vel_mps=-1.0))), "-1.0"),
    ("sim.randomization.mass_scale", dict(sim=SimConfig(randomization=RandomizationConfig(mass_scale=[1.1, 0.9]))), "[1.1, 0.9]"),
    ("sim.randomization.k_f_scale", dict(sim=SimConfig(randomization=RandomizationConfig(k_f_scale=[0.0, 1.0]))), "[0.0, 1.0]"),
    ("sim.randomization.latency_extra_steps", dict(sim=SimConfig(randomization=RandomizationConfig(latency_extra_steps=[-1, 2]))), "-1"),
])
def test_bad_options_name_their_field_and_value(planar, field, kw, msg):
    with pytest.raises(ConfigError) as e:
        make_sim([planar], 1, **kw)
    assert e.value.field == field and msg in str(e.value)


@pytest.mark.parametrize("preset", ["aerial_gym", "aerial_gym_disturbance", "aerial_gym_sim2real_noise"])
def test_aerial_gym_presets_compose_and_fly(planar, preset):
    from tests.conftest import compose_obj

    cfg = compose_obj("evaluate", [f"sim={preset}", "motor=aerial_gym", "design=planar"])
    assert cfg.sim.max_body_rate_rad_s == 100.0 and cfg.sim.damping == DampingConfig(0.01, 0.01)
    assert cfg.motor.discretization == "discrete_rk4" and cfg.motor.reset == "uniform_thrust" and cfg.motor.tau_up_s == 0.047
    assert (cfg.sim.disturbance.probability == 0.02) == (preset == "aerial_gym_disturbance")
    assert (cfg.sim.obs_noise.attitude_rad == pytest.approx(math.pi / 1032, rel=1e-4)) == (preset == "aerial_gym_sim2real_noise")
    sim = make_sim([planar], 16, motor=cfg.motor, sim=cfg.sim)
    for _ in range(5):
        sim.step(hover(sim, planar).expand(16, 6))
    assert torch.isfinite(sim.obs).all()


def test_calibration_table_sets_each_setting_beside_the_paper(tmp_path):
    """docs/diagnostics/calibrate.py's table from finished settings (the GPU study's output), and its
    override merging (later wins, Hydra refuses duplicates)."""
    import importlib.util
    import json
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("calibrate", Path(__file__).parents[1] / "docs" / "diagnostics" / "calibrate.py")
    cal = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cal)
    merged = cal.merged(cal.BASE, ["evaluation=paper", "motor=aerial_gym"])
    assert merged == ["task=task_b", "evaluation=paper", "sim.device=cuda", "motor=aerial_gym"]
    g = cal.groups(list(cal.SETTINGS))  # settings differing only in airframe constants share one simulation
    assert ["ours", "k_f_1.286e-5"] in g and ["aerial_gym", "aerial_gym_k_f"] in g and len(g) == len(cal.SETTINGS) - 2
    (tmp_path / "calibration").mkdir()
    for name, (p, f) in {"aerial_gym": (24.0, 27.0), "ours": (30.0, 33.0)}.items():
        rows = [{"setting": name, "overrides": " ".join(cal.SETTINGS[name]), "design": d, "task": "task_b", "evaluation": "quick",
                 "task_performance": v, "gates_crossed": v + 1, "gates_missed": 0.1, "crash_rate": 0.0, "mean_speed_mps": 3.0,
                 "paper": cal.PAPER[d], "wall_s": 1.0, "device": "H100"} for d, v in (("planar", p), ("franchi", f))]
        (tmp_path / "calibration" / f"{name}.json").write_text(json.dumps(rows))
    lines = cal.write_table(tmp_path).read_text().splitlines()
    body = [ln for ln in lines if ln.startswith("| ours") or ln.startswith("| aerial_gym")]
    assert body[0].startswith("| ours | 30.0 | 33.0 | 1.10 |") and body[1].startswith("| aerial_gym | 24.0 | 27.0 | 1.12 |")
    assert "`sim=aerial_gym motor=aerial_gym`" in body[1]


@pytest.mark.parametrize("name", ["default", "drag", "latency", "randomization_second_order", "all"])
def test_a_specialised_step_kernel_steps_as_the_generic_one_bit_for_bit(name):
    """sim.specialize_kernel compiles only the paths the options use; the generic kernel (every path compiled in,
    each checked at run time) must give the same state, outputs and random streams, step for step, with resets."""
    motor_kw, sim_kw = ({}, {}) if name == "default" else OPTIONS[name]
    cfg = dict(motor=MotorConfig(**motor_kw), task=TaskConfig(episode_s=0.3))
    sims = [make_sim([random_airframe(np.random.default_rng(3), 6)] * 2, 32, sim=SimConfig(specialize_kernel=spec, **sim_kw), **cfg)
            for spec in (True, False)]
    assert sims[0]._step_kernel is not sims[1]._step_kernel or name == "all"
    g = torch.Generator().manual_seed(4)
    resets = 0
    for _ in range(40):  # several episodes of 30 steps: resets and their per-episode draws included
        a = torch.rand(64, 6, generator=g) * 2 - 1
        for s in sims:
            s.step(a)
        records = [{**s.state_record(), "obs": s.obs, "reward": s.reward, "done": s.done, "final_obs": s.final_obs} for s in sims]
        for k, v in records[0].items():
            assert torch.equal(v, records[1][k]), k
        resets += int(sims[0].done.sum())
    assert resets >= 64  # every environment went through an episode end (time-outs at 30 steps, or crashes) and its reset
