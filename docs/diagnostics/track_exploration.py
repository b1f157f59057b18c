"""Exploration statistics of one PPO run on planar task B, every 25 epochs (what BENCHMARKS.md tabulates).

Usage (repo root): PYTHONPATH=. python docs/diagnostics/track_exploration.py <epochs> "<PPOConfig overrides as a dict>" <threads> [seed]
e.g.  ... 1000 "{'value_norm_ema': 0.05, 'curriculum_start': 300, 'curriculum_length': 1200}" 1
`hexdesign-evaluate` records the same statistics in training_curves.csv."""
import sys
import time

import numpy as np
import torch

from hexdesign.design.build import build_airframe
from hexdesign.rl.config import PPOConfig
from hexdesign.rl.ppo import BatchedPPO
from hexdesign.sim.config import *
from hexdesign.sim.simulator import Simulator
from tests.conftest import compose_obj

torch.set_num_threads(int(sys.argv[3]) if len(sys.argv) > 3 else 1)
seed = int(sys.argv[4]) if len(sys.argv) > 4 else 0
epochs = int(sys.argv[1]); kw = eval(sys.argv[2]) if len(sys.argv) > 2 else {}
task_kw = kw.pop('task', {})
c = compose_obj("inspect"); af = build_airframe(compose_obj("inspect",["design=planar"]).design, c.airframe).airframe
cfg = PPOConfig(**{'envs_per_seed': 2048, 'minibatch_size': 8192, **kw})
task = TaskConfig(**task_kw)
sim = Simulator([af], np.zeros(cfg.envs_per_seed, int), task, MotorConfig(), SimConfig(), seed=seed)
tr = BatchedPPO(sim, [seed], cfg); t=time.time()
acc = {'rew': 0., 'dist': 0., 'cross': 0., 'miss': 0., 'crash': 0., 'n': 0}
orig = sim.step
def step(a=None):
    orig(a)
    acc['dist'] += float((sim.gate - sim.pos).norm(dim=1).mean()); acc['n'] += 1
    acc['cross'] += float((sim.gate_event > 0).sum()); acc['miss'] += float((sim.gate_event < 0).sum()); acc['crash'] += float(sim.terminated.sum())
sim.step = step
for e in range(1, epochs+1):
    st = tr.train_epoch()
    if e % 25 == 0:
        n = acc['n']; eps = n * sim.num_envs / 500
        print(e, round(time.time()-t), 'rew %.3f dist %.3f cross/ep %.3f miss/ep %.3f crash/1000steps %.2f lr %.1e std %.3f vstd %.2f' % (float(st['reward'][0]), acc['dist']/n, acc['cross']/eps, acc['miss']/eps, 1000*acc['crash']/(n*sim.num_envs), float(tr.lr[0]), float(tr.model.log_std.exp().mean()), float(tr.model.value_norm.var.sqrt()[0,0,0])), flush=True)
        acc = {k: 0. for k in acc}; acc['n'] = 0
