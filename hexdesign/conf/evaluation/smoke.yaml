# @package _global_
# CPU smoke (2 cores, about 2.5 minutes): shows the pipeline end to end and that it learns (BENCHMARKS.md:
# 14 to 144 against -71 untrained over three seed sets; with DESIGN.md's curriculum it mostly hovered).
# It also selects the easier task=smoke variant (1.5 m gates in a line), the scaled-down ppo=smoke and the CPU.
defaults:
  - override /task: smoke
  - override /ppo: smoke

sim:
  device: cpu
evaluation:
  name: smoke
  seeds: 2
  epochs: [300, 300]
  keep: [1, 1]
  ranking_episodes: 256
  final_episodes: 1024
  log_every: 5
