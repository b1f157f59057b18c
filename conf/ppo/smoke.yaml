# Scaled-down PPO for CPU smoke runs: fewer environments, a compressed curriculum.
defaults:
  - default
  - _self_

envs_per_seed: 1024
minibatch_size: 4096
curriculum_start: 50
curriculum_length: 200
