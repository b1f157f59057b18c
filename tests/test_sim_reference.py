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
        np.testing.assert_array_equal(sim.ep_end.numpy()[both_done], out["ep_end"][both_done], err_msg=f"ep_end at step {t}")
        checked["alive"] += alive.sum()
        checked["done"] += both_done.sum()
        checked["gates"] += (out["gate_event"] != 0).sum()
        sim.set_curriculum(0.3 if t >= 250 else 0.0)
    assert checked["done"] > 20 and checked["gates"] > 20 and checked["alive"] > 50_000


def test_changed_reward_weights_change_the_kernel_and_the_reference_alike():
    """task.reward feeds both the warp kernel and the float64 reference: with every weight and margin changed,
    the two still agree step by step, and the kernel's rewards differ from those of the default weights
    (same seed and actions, so the same flights)."""
    from dataclasses import replace

    from hexdesign.sim.config import RewardConfig

    weights = RewardConfig(progress=1.5, path=0.5, no_progress=3.0, no_progress_margin_m=0.3, body_rate=0.7, body_rate_free_rad_s=4.0,
                           tilt=5.0, tilt_free_deg=30.0, heading=0.2, crash=40.0, gates=3.0)
    rng = np.random.default_rng(2)
    afs = [random_airframe(rng, name=f"r{i}") for i in range(2)]
    task = TaskConfig(**DETERMINISTIC_GATES, gate_size_m=1.0)
    changed, default = (make_sim(afs, 64, task=t, seed=5) for t in (replace(task, reward=weights), task))
    par = params64(changed)
    gen = torch.Generator().manual_seed(1)
    differ = 0
    for t in range(150):
        c = 0.4 if t >= 75 else 0.0
        before = snapshot(changed)
        act = (0.1 + 0.8 * torch.randn(changed.num_envs, 6, generator=gen)).clamp(-1.2, 1.2)
        changed.step(act)
        default.step(act)
        _, out = reference.step(before, par, act.double().numpy(), changed.task, changed.motor, changed.cfg, c, rand=lambda *s: np.zeros(s))
        np.testing.assert_allclose(changed.reward.numpy(), out["reward"], rtol=1e-3, atol=1e-3, err_msg=f"reward at step {t}")
        np.testing.assert_array_equal(changed.pos.numpy(), default.pos.numpy())  # the weights change no flight
        differ += int((np.abs(changed.reward.numpy() - default.reward.numpy()) > 1e-3).sum())
        for sim in (changed, default):
            sim.set_curriculum(0.4 if t + 1 >= 75 else 0.0)
    assert differ > changed.num_envs * 100  # most steps of most environments
