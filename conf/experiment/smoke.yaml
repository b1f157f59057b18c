# @package _global_
# The README's main job: a complete BO -> CMA-ES study with real PPO evaluations on 2 CPU cores
# (~4 minutes). Each evaluation trains two seeds on the smoke task and keeps the better; the planar
# reference is evaluated too. Most random hex15 designs cannot hover and score 0 untrained.
defaults:
  - override /evaluation: smoke
  - override /task: smoke
  - override /optimizer: smoke     # its stages (conf/optimizer/smoke.yaml); optimizer=<other> on the command line replaces them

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
