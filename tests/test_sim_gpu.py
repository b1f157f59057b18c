"""The same kernels on CUDA (with CUDA-graph replay) agree with the CPU run. Skipped without a GPU."""

import numpy as np
import pytest
import torch

from hexdesign.sim.config import SimConfig
from tests.simutil import make_sim, random_airframe

pytestmark = pytest.mark.gpu


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_graph_step_matches_cpu_step():
    rng = np.random.default_rng(0)
    afs = [random_airframe(rng, name=f"r{i}") for i in range(3)]
    sims = {d: make_sim(afs, 512, sim=SimConfig(device=d, cuda_graph=True), seed=4) for d in ("cpu", "cuda")}
    gen = torch.Generator().manual_seed(1)
    for t in range(40):
        act = 0.1 + 0.5 * torch.randn(sims["cpu"].num_envs, 6, generator=gen)
        for d, s in sims.items():
            s.actions.copy_(act.to(d))
            s.step()
        for k in ["pos", "vel", "omega", "obs", "reward"]:
            a, b = getattr(sims["cpu"], k), getattr(sims["cuda"], k).cpu()
            np.testing.assert_allclose(b.numpy(), a.numpy(), rtol=1e-3, atol=1e-3, err_msg=f"{k} at step {t}")
    assert sims["cuda"]._graph is not None


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
@pytest.mark.parametrize("specialize,sync", [(True, False), (False, False), (True, True)])
def test_cuda_graph_step_with_every_option_matches_cpu_step(specialize, sync):
    """The options (issue 20) on CUDA: the same per-environment random streams give the same pushes, noise,
    per-episode scales and latencies as on the CPU (fast math off so that the draws compare closely). The variants
    tell a failure's cause apart: the specialised or the generic kernel; a host sync after every step (passing only
    with it would mean the step and torch's copies race on their streams)."""
    from dataclasses import replace

    from tests.test_sim_options import OPTIONS

    motor_kw, sim_kw = OPTIONS["all"]
    from hexdesign.sim.config import MotorConfig

    rng = np.random.default_rng(0)
    afs = [random_airframe(rng, name=f"r{i}") for i in range(3)]
    sims = {d: make_sim(afs, 512, motor=MotorConfig(**motor_kw), seed=4,
                        sim=replace(SimConfig(**sim_kw), device=d, fast_math=False, specialize_kernel=specialize)) for d in ("cpu", "cuda")}
    gen = torch.Generator().manual_seed(1)
    for t in range(20):
        act = 0.1 + 0.5 * torch.randn(sims["cpu"].num_envs, 6, generator=gen)
        done_before = sims["cpu"].done.clone()
        for d, s in sims.items():
            s.actions.copy_(act.to(d))
            s.step()
        if sync:
            torch.cuda.synchronize()
        for k in ["pos", "vel", "omega", "obs", "reward", "speed", "dr_scale", "latency", "disturbance"]:
            a, b = getattr(sims["cpu"], k), getattr(sims["cuda"], k).cpu()
            bad = ~np.isclose(b.numpy(), a.numpy(), rtol=1e-3, atol=1e-3).reshape(len(a), -1).all(1)
            where = (f"{k} at step {t}: {bad.sum()} envs differ (first {np.flatnonzero(bad)[:5].tolist()}), "
                     f"{int(done_before[torch.as_tensor(bad)].sum())} of them reset at the previous step, "
                     f"{int(sims['cpu'].done[torch.as_tensor(bad)].sum())} end their episode now")
            np.testing.assert_allclose(b.numpy(), a.numpy(), rtol=1e-3, atol=1e-3, err_msg=where)
