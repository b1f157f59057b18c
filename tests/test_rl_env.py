import numpy as np
import torch
from torchrl.envs.utils import check_env_specs

from hexdesign.design.build import build_airframe
from hexdesign.rl.env import MultirotorEnv
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.simulator import Simulator


def test_torchrl_env_specs_and_rollout_with_auto_reset(design_of, constants):
    af = build_airframe(design_of("franchi"), constants).airframe
    sim = Simulator([af], np.zeros(32, dtype=np.int64), TaskConfig(), MotorConfig(), SimConfig())
    env = MultirotorEnv(sim)
    check_env_specs(env)
    env.set_seed(3)
    td = env.rollout(60, break_when_any_done=False)
    assert td.batch_size == torch.Size([32, 60])
    assert td["next", "observation"].shape == (32, 60, 15)
    done = td["next", "done"][..., 0]
    assert done.any()  # random actions crash within 60 steps
    # after a done, the next step starts from a fresh episode near the start region
    i, t = map(int, done.nonzero()[0])
    if t + 1 < 60:
        assert float(td["observation"][i, t + 1, 0]) > 0.3  # gate (origin) minus a start x in [-1, -0.5]
