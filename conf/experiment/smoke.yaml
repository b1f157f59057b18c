# @package _global_
# The README's main job: a complete BO -> CMA-ES study with real PPO evaluations on 2 CPU cores
# (~4 minutes). Each evaluation trains two seeds on the smoke task and keeps the better; the planar
# reference is evaluated too. Most random hex15 designs cannot hover and score 0 untrained.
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
  seeds: 2          # two seeds x 300 epochs: the best trained designs learn (BENCHMARKS.md); with one x 150 all hovered
  epochs: [300]
  keep: [1]
  ranking_episodes: 64
  final_episodes: 256
optimizer:
  study_name: smoke
  storage: sqlite:///outputs/smoke.db
  stages:
    - {name: bo, kind: gp, budget: 5, patience: 0, n_startup: 3, seed: 0}
    - {name: cmaes, kind: cmaes, budget: 4, patience: 0, sigma0: 0.25, popsize: 4, seed: 0}
