# @package _global_
# The README's main job: a complete BO -> CMA-ES study with real PPO evaluations on 2 CPU cores
# (~10 minutes). Each evaluation is one seed on the smoke task; the planar reference is evaluated too.
defaults:
  - override /evaluation: smoke
  - override /task: smoke

sim:
  device: cpu
ppo:
  envs_per_seed: 512
  minibatch_size: 2048
evaluation:
  name: smoke_study
  seeds: 1
  epochs: [150]
  keep: [1]
  ranking_episodes: 64
  final_episodes: 256
optimizer:
  study_name: smoke
  storage: sqlite:///outputs/smoke.db
  stages:
    - {name: bo, kind: gp, budget: 5, patience: 0, n_startup: 3, seed: 0}
    - {name: cmaes, kind: cmaes, budget: 4, patience: 0, sigma0: 0.25, popsize: 4, seed: 0}
