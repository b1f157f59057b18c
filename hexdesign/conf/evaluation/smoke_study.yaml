# experiment=smoke's protocol (the README's main job, 2 CPU cores): two seeds x 300 epochs on the smoke
# task, the better one kept (the best trained designs learn, BENCHMARKS.md; with one x 150 all hovered).
# Both seeds go on at 150 epochs (keep 2): that boundary is where the study's pruner may stop a design
# whose better seed ranks low (multi-fidelity across designs, conf/optimizer/smoke.yaml).
# A group option (not fields of the preset), so `experiment=smoke evaluation=quick` gives quick.
defaults:
  - /schema/evaluation/evaluation@_here_
  - _self_

name: smoke_study
seeds: 2
epochs: [150, 150]
keep: [2, 1]
ranking_episodes: 64
final_episodes: 256
log_every: 5
