# The paper's protocol (§III-D/E): 8 seeds x 800 epochs -> best 6 +800 -> best 4 +3200 -> best one, 40,000 episodes.
defaults:
  - /schema/evaluation/evaluation@_here_
  - _self_

name: paper
seeds: 8
epochs: [800, 800, 3200]
keep: [6, 4, 1]
ranking_episodes: 4096
final_episodes: 40000
