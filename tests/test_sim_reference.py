"""The warp step against the independent float64 array reference (hexdesign.sim.reference)."""

import numpy as np
import pytest
import torch

from hexdesign.sim import reference
from hexdesign.sim.config import MotorConfig, TaskConfig
from tests.simutil import make_sim, params64, random_airframe, snapshot

DETERMINISTIC_GATES = dict(lateral_m=[0.1, 0.1], vertical_m=[-0.05, -0.05], jump_probability=0.0)


@pytest.mark.parametrize("motor_kind", ["first_order", "second_order"])
def test_warp_step_matches_float64_reference_over_500_steps(motor_kind):
    rng = np.random.default_rng(0)
    afs = [random_airframe(rng, name=f"r{i}") for i in range(4)]
    task = TaskConfig(**DETERMINISTIC_GATES, gate_size_m=1.0)
    motor = MotorConfig(kind=motor_kind, rate_limit_rps_per_s=3000.0)
    sim = make_sim(afs, 64, task=task, motor=motor, seed=3)
    par = params64(sim)
    gen = torch.Generator().manual_seed(0)
    checked = {"alive": 0, "done": 0, "gates": 0}
    for t in range(500):
        before = snapshot(sim)
        # a hover-ish mean with noise, so that episodes last and cross gates
        act = (0.1 * torch.ones(sim.num_envs, 6) + 0.6 * torch.randn(sim.num_envs, 6, generator=gen)).clamp(-1.2, 1.2)
        sim.step(act)
        ref, out = reference.step(before, par, act.double().numpy(), task, motor, sim.cfg, 0.3 if t > 250 else 0.0,
                                  rand=lambda *s: np.zeros(s))
        done = (sim.terminated | sim.truncated).bool().numpy()
        alive = ~done & ~(out["terminated"] | out["truncated"])
        after = snapshot(sim)
        for k in ["pos", "quat", "vel", "omega", "speed", "gate", "gate_prev", "d_best", "crossed", "missed"]:
            np.testing.assert_allclose(after[k][alive], ref[k][alive], rtol=2e-4, atol=2e-4, err_msg=f"{k} at step {t}")
        np.testing.assert_allclose(sim.obs.numpy()[alive], out["obs"][alive], rtol=2e-4, atol=2e-4)
        both_done = done & (out["terminated"] | out["truncated"])
        for k in ["reward", "gate_event"]:
            np.testing.assert_allclose(getattr(sim, k).numpy(), out[k], rtol=1e-3, atol=1e-3, err_msg=f"{k} at step {t}")
        np.testing.assert_allclose(sim.final_obs.numpy()[both_done], out["final_obs"][both_done], rtol=2e-4, atol=2e-4)
        np.testing.assert_array_equal(sim.ep_crossed.numpy()[both_done], out["ep_crossed"][both_done])
        checked["alive"] += alive.sum()
        checked["done"] += both_done.sum()
        checked["gates"] += (out["gate_event"] != 0).sum()
        sim.set_curriculum(0.3 if t >= 250 else 0.0)
    assert checked["done"] > 20 and checked["gates"] > 20 and checked["alive"] > 50_000
