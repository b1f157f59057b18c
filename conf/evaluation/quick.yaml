# About a minute on one H100: a short halving for interactive use and optimizer studies.
defaults:
  - evaluation_schema
  - _self_

name: quick
seeds: 4
epochs: [300, 300]
keep: [2, 1]
ranking_episodes: 2048
final_episodes: 8192
