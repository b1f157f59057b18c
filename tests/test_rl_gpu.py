"""The CUDA-graph minibatch update gives the same training as the eager one. Skipped without a GPU."""

import numpy as np
import pytest
import torch

from hexdesign.design.build import build_airframe
from hexdesign.rl.ppo import BatchedPPO
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.simulator import Simulator
from tests.rlutil import synthetic_rollout, tiny_cfg

pytestmark = [pytest.mark.gpu, pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")]


@pytest.mark.parametrize("fused_adam,loss_impl,compile_loss", [(False, "native", False), (True, "native", False), (True, "torchrl", False),
                                                             (True, "native", True)])
def test_graphed_update_equals_eager_update(design_of, constants, fused_adam, loss_impl, compile_loss):
    if compile_loss:
        pytest.importorskip("triton", reason="torch.compile on CUDA needs triton")
    af = build_airframe(design_of("planar"), constants).airframe
    trainers = []
    for graph in (False, True):
        cfg = tiny_cfg(envs_per_seed=64, horizon=8, minibatch_size=128, update_epochs=4, cuda_graph=graph, fused_adam=fused_adam,
                       loss_impl=loss_impl, compile_loss=compile_loss and graph)  # compiled and graphed against plain eager
        sim = Simulator([af], np.zeros(3 * 64, dtype=np.int64), TaskConfig(), MotorConfig(), SimConfig(device="cuda"))
        trainers.append(BatchedPPO(sim, [1, 2, 3], cfg))
    gen = torch.Generator().manual_seed(0)
    n = 64 * 8
    for _ in range(3):
        ro = synthetic_rollout(3, 64, 8, 6, gen)
        ro = type(ro)(**{k: None if v is None else v.cuda() for k, v in ro.__dict__.items()})
        perms = torch.stack([torch.stack([torch.randperm(n, generator=gen) for _ in range(3)]) for _ in range(4)]).cuda()
        for tr in trainers:
            tr.update(ro, perms)
    assert trainers[1]._update.graph is not None
    for pe, pg in zip(trainers[0].model.parameters(), trainers[1].model.parameters()):
        np.testing.assert_allclose(pg.detach().cpu().numpy(), pe.detach().cpu().numpy(), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(trainers[1].lr.cpu().numpy(), trainers[0].lr.cpu().numpy(), rtol=1e-5)


def test_cuda_phase_times_add_up_to_the_wall_time_of_synchronized_epochs(design_of, constants):
    """The CUDA events of the rollout and update spans cover the epochs' work (no host sync in between)."""
    import time

    af = build_airframe(design_of("planar"), constants).airframe
    sim = Simulator([af], np.zeros(2 * 256, dtype=np.int64), TaskConfig(), MotorConfig(), SimConfig(device="cuda"))
    tr = BatchedPPO(sim, [0, 1], tiny_cfg(envs_per_seed=256, horizon=8, minibatch_size=512, update_epochs=2))
    tr.train_epoch()
    tr.timer.collect()
    torch.cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(5):
        tr.train_epoch()
    torch.cuda.synchronize()
    wall = time.perf_counter() - t0
    t = tr.timer.collect()
    assert t["rollout"] > 0 and t["update"] > 0 and 0.5 * wall < t["rollout"] + t["update"] <= 1.05 * wall


@pytest.mark.parametrize("popart,sync", [(False, False), (True, False), (False, True)])
def test_graphed_rollout_equals_eager_rollout_across_updates(design_of, constants, popart, sync):
    """The rollout captured once (policy and warp step, then GAE and the value normalizer, in one torch
    graph) and replayed sees the updated weights and the advanced simulation: the same transitions and
    targets as eager rollouts. sync: a host sync after every eager step (passing only with it would mean the
    eager step and torch's reads race on their streams)."""
    af = build_airframe(design_of("franchi"), constants).airframe
    trainers = []
    for graph in (False, True):
        cfg = tiny_cfg(envs_per_seed=128, horizon=8, minibatch_size=256, update_epochs=2, rollout_cuda_graph=graph,
                       value_norm_preserve=popart)
        sim = Simulator([af], np.zeros(2 * 128, dtype=np.int64), TaskConfig(), MotorConfig(), SimConfig(device="cuda"), seed=3)
        trainers.append(BatchedPPO(sim, [5, 6], cfg))
    if sync:
        eager_sim = trainers[0].sim
        plain_step = eager_sim.step
        eager_sim.step = lambda actions=None: (plain_step(actions), torch.cuda.synchronize())
    for epoch in range(4):  # eager, capture + replay, replay, replay
        ros = [tr.rollout() for tr in trainers]
        for key in ("raw_obs", "obs", "actions", "log_prob", "reward", "gate_event", "terminated", "value", "advantage", "returns"):
            a, b = getattr(ros[0], key), getattr(ros[1], key)
            np.testing.assert_allclose(b.float().cpu().numpy(), a.float().cpu().numpy(), rtol=1e-4, atol=1e-5, err_msg=f"{key}, epoch {epoch}")
        perms = torch.stack([torch.stack([torch.randperm(128 * 8, device="cuda") for _ in range(2)]) for _ in range(2)])
        for tr, ro in zip(trainers, ros):
            tr.update(ro, perms)
    assert trainers[1]._rollout.graph is not None and trainers[0]._rollout.graph is None
    torch.testing.assert_close(trainers[1].model.value_norm.mean, trainers[0].model.value_norm.mean, rtol=1e-4, atol=1e-5)


def test_a_failed_capture_falls_back_eagerly_and_leaves_random_draws_as_they_were():
    """A capture that fails midway (here: a host sync inside it, as a library's `.item()` would be) must not leave
    torch's CUDA generator in capture mode: the fallback and every later draw give what eager calls give."""
    import warnings

    from hexdesign.rl.graphed import GraphedCall

    x = torch.zeros(4, device="cuda")

    def fn():
        x.add_(torch.randn(4, device="cuda"))
        float(x.sum())  # no capture can hold a host sync
        return x

    torch.cuda.manual_seed(0)
    call = GraphedCall(fn, True, torch.device("cuda"), "test")
    call()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        call()
    assert any("capture failed" in str(w.message) for w in caught) and call.graph is None
    after = torch.randn(3, device="cuda")
    torch.cuda.manual_seed(0)
    y = torch.zeros(4, device="cuda")
    for _ in range(2):
        y.add_(torch.randn(4, device="cuda"))
    assert torch.equal(x, y) and torch.equal(after, torch.randn(3, device="cuda"))
