"""A torchrl environment over the batched warp simulation (batch size N, one airframe per env).

The simulator resets finished environments inside its step; this wrapper reports the terminal
observation of such a step as `next.observation` (torchrl's convention) and answers the partial
reset that follows with the new episode's first observation, which the simulator already holds.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.data import Binary, Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from hexdesign.sim.simulator import OBS_DIM, Simulator


class MultirotorEnv(EnvBase):
    def __init__(self, sim: Simulator, curriculum: float = 1.0):
        super().__init__(device=sim.device, batch_size=torch.Size([sim.num_envs]))
        self.sim = sim
        self.curriculum = curriculum
        self._seed = 0
        n, m = sim.num_envs, sim.num_motors
        self.observation_spec = Composite(observation=Unbounded(shape=(n, OBS_DIM), device=self.device), shape=(n,))
        self.action_spec = Bounded(low=-1.0, high=1.0, shape=(n, m), device=self.device)
        self.reward_spec = Unbounded(shape=(n, 1), device=self.device)
        flag = lambda: Binary(n=1, shape=(n, 1), dtype=torch.bool, device=self.device)
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=(n,))

    def _reset(self, tensordict: TensorDict | None = None, **kwargs) -> TensorDict:
        partial = tensordict is not None and "_reset" in tensordict.keys()
        if not partial:  # a full reset starts every environment anew from the seed
            self.sim.reset(self._seed)
        self.sim.set_curriculum(self.curriculum)
        z = torch.zeros(self.sim.num_envs, 1, dtype=torch.bool, device=self.device)
        return TensorDict({"observation": self.sim.obs.clone(), "done": z, "terminated": z.clone(), "truncated": z.clone()},
                          batch_size=self.batch_size, device=self.device)

    def _step(self, tensordict: TensorDict) -> TensorDict:
        self.sim.step(tensordict["action"])
        done = self.sim.done[:, None]
        obs = torch.where(done, self.sim.final_obs, self.sim.obs)
        return TensorDict({
            "observation": obs.clone(), "reward": self.sim.reward[:, None].clone(), "done": done.clone(),
            "terminated": self.sim.terminated.bool()[:, None].clone(), "truncated": self.sim.truncated.bool()[:, None].clone(),
        }, batch_size=self.batch_size, device=self.device)

    def _set_seed(self, seed: int | None) -> None:
        self._seed = int(seed or 0)
