"""Analytic checks of the simulator: free fall, hover, yaw torque, torque-free rotation, motors, gates, crashes."""

import math

import numpy as np
import pytest
import torch

from hexdesign.design.build import build_airframe
from hexdesign.design.feasibility import hover_thrusts
from hexdesign.sim.config import MotorConfig, TaskConfig
from hexdesign.sim.reference import quat_to_matrix
from tests.simutil import make_sim

DT = 0.01


@pytest.fixture
def planar(design_of, constants):
    return build_airframe(design_of("planar"), constants).airframe


def still(sim, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0)):
    """Put every environment at rest, level, at pos with velocity vel."""
    sim.pos[:] = torch.tensor(pos)
    sim.vel[:] = torch.tensor(vel)
    sim.omega.zero_()
    sim.quat[:] = torch.tensor([0.0, 0.0, 0.0, 1.0])
    sim.gate_prev[:] = sim.pos
    sim.d_best[:] = torch.linalg.norm(sim.gate - sim.pos, dim=1)


def hover(sim, af):
    t = hover_thrusts(af)
    sim.speed[:] = torch.tensor(np.sqrt(t / af.k_f), dtype=torch.float32)
    return sim.hover_actions(t[None])


def test_free_fall_at_minimum_thrust_matches_the_analytic_trajectory(planar):
    sim = make_sim([planar], 4)
    still(sim, pos=(-0.8, 0.0, 0.0))
    sim.set_curriculum(20.0)  # widen the distance-crash margin (0.5 + 2c) so the fall is not cut short
    a = 6 * planar.thrust_min / planar.mass - 9.81
    for k in range(1, 101):
        sim.step(-torch.ones(4, 6))
        t = k * DT
        z_exact = 0.5 * a * t * t
        assert float(sim.pos[0, 2]) == pytest.approx(z_exact, abs=abs(a) * DT * t / 2 + 1e-4)  # semi-implicit Euler: O(dt)
    np.testing.assert_allclose(sim.vel[:, 2].numpy(), a * 1.0, rtol=1e-4)
    np.testing.assert_allclose(sim.pos[:, :2].numpy(), [[-0.8, 0.0]] * 4, atol=1e-5)


def test_planar_at_hover_speeds_stays_put(planar):
    sim = make_sim([planar], 4)
    still(sim, pos=(-0.8, 0.1, 0.2))
    act = hover(sim, planar)
    for _ in range(400):
        sim.step(act)
    np.testing.assert_allclose(sim.pos.numpy(), [[-0.8, 0.1, 0.2]] * 4, atol=2e-3)
    assert float(sim.omega.abs().max()) < 1e-3
    assert not sim.done.any()


def test_unbalanced_spins_give_the_predicted_yaw_acceleration(planar):
    sim = make_sim([planar], 1)
    still(sim, pos=(-0.8, 0.0, 0.0))
    act = hover(sim, planar)
    act[:, 0::2] += 0.1  # CCW motors faster, CW slower
    act[:, 1::2] -= 0.1
    cmd = planar.speed_min_rps + 0.5 * (act[0].numpy() + 1) * (planar.speed_max_rps - planar.speed_min_rps)
    sim.speed[:] = torch.tensor(cmd, dtype=torch.float32)  # no motor transient
    sim.step(act)
    thrust = planar.k_f * cmd**2
    tau_z = -planar.c_q * np.sum(planar.layout.spins * thrust)
    np.testing.assert_allclose(float(sim.omega[0, 2]), DT * tau_z / planar.inertia[2, 2], rtol=1e-3)
    assert abs(float(sim.omega[0, 0])) < 1e-6 and abs(float(sim.omega[0, 1])) < 1e-6
    # and balanced spins cancel it
    sim2 = make_sim([planar], 1)
    still(sim2, pos=(-0.8, 0.0, 0.0))
    sim2.step(hover(sim2, planar))
    assert abs(float(sim2.omega[0, 2])) < 1e-7


def test_torque_free_rotation_conserves_angular_momentum_and_energy(planar):
    rng = np.random.default_rng(0)
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    J = rot @ np.diag([2e-3, 3e-3, 5e-3]) @ rot.T  # non-principal body axes
    from dataclasses import replace

    free = replace(planar, inertia=J, k_f=0.0)  # no thrust, no torque
    sim = make_sim([free], 1, task=TaskConfig(crash_tilt_deg=180.0))  # tumbling must not end the episode
    still(sim, pos=(-0.8, 0.0, 0.0))
    sim.omega[:] = torch.tensor([3.0, -2.0, 4.0])
    sim.set_curriculum(1e3)  # falling without thrust must not trigger the distance crash
    def invariants():
        R = quat_to_matrix(np, sim.quat.double().numpy())[0]
        w = sim.omega[0].double().numpy()
        return R @ J @ w, 0.5 * w @ J @ w
    L0, E0 = invariants()
    for _ in range(100):
        sim.step(torch.zeros(1, 6))
    L1, E1 = invariants()
    assert int(sim.steps[0]) == 100
    np.testing.assert_allclose(L1, L0, rtol=0.01, atol=1e-2 * np.linalg.norm(L0))
    assert E1 == pytest.approx(E0, rel=0.01)
    assert np.linalg.norm(sim.omega[0].numpy() - np.array([3.0, -2.0, 4.0])) > 0.1  # it really precessed


def test_first_order_motor_reaches_63_percent_at_one_time_constant(planar):
    sim = make_sim([planar], 1, motor=MotorConfig(tau_up_s=0.05, tau_down_s=0.05))
    still(sim, pos=(-0.8, 0.0, 0.0))
    for _ in range(5):
        sim.step(torch.ones(1, 6))
    frac = (sim.speed[0] - 83.0) / (400.0 - 83.0)
    np.testing.assert_allclose(frac.numpy(), 1 - math.exp(-1), rtol=1e-4)


def test_second_order_motor_respects_its_rate_limit(planar):
    limit = 2000.0
    sim = make_sim([planar], 1, motor=MotorConfig(kind="second_order", wn_rad_s=80.0, zeta=0.7, rate_limit_rps_per_s=limit))
    still(sim, pos=(-0.8, 0.0, 0.0))
    prev = sim.speed.clone()
    rates = []
    for k in range(30):
        sim.step(torch.ones(1, 6) if k < 15 else -torch.ones(1, 6))
        rates.append(float(((sim.speed - prev) / DT).abs().max()))
        prev = sim.speed.clone()
    assert max(rates) <= limit * (1 + 1e-5)
    assert max(rates) >= 0.99 * limit  # the limit is actually reached


def test_commands_outside_the_limits_are_clipped(planar):
    sim = make_sim([planar], 2)
    still(sim, pos=(-0.8, 0.0, 0.0))
    sim.set_curriculum(100.0)  # no distance crash while climbing at full thrust
    for _ in range(60):
        sim.step(torch.tensor([[5.0] * 6, [-5.0] * 6]))
    assert float(sim.speed[0].max()) <= 400.0 and float(sim.speed[0].min()) > 399.0
    assert float(sim.speed[1].min()) == pytest.approx(83.0)
