# experiment=smoke's PPO: the default settings at 512 environments per seed (2 CPU cores).
# A group option (not fields of the preset), so `experiment=smoke ppo=smooth` gives smooth.
defaults:
  - default
  - _self_

envs_per_seed: 512
minibatch_size: 2048
