# Scaled-down PPO for CPU smoke runs: fewer environments per seed, otherwise the default.
defaults:
  - default
  - _self_

envs_per_seed: 1024
minibatch_size: 4096
