# About a minute on one H100 (4 runs x 8,192 envs): interactive use and optimizer studies. The best of 4
# seeds after 1,200 epochs, no halving: with 4 x 300 -> 2 x 300 the curriculum (from epoch 300) had barely
# begun and a 32-evaluation H100 study scored 0 for all designs but one; at 1,200 epochs 6 of 8 H200 seeds
# learn task B, and before ~800 epochs learning and hovering seeds rank alike (BENCHMARKS.md).
defaults:
  - /schema/evaluation/evaluation@_here_
  - _self_

name: quick
seeds: 4
epochs: [1200]
keep: [1]
ranking_episodes: 2048
final_episodes: 8192
