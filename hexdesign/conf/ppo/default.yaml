# PPO (DESIGN.md §9): the authors' rl_games settings, with the curriculum moved later and a value
# normalizer that follows the returns: with DESIGN.md's curriculum (ppo=design) 24 of 24 H100 runs hover
# on task B, with these 6 of 8 learn (BENCHMARKS.md). Any field: ppo.lr=1e-4, ppo.envs_per_seed=4096, ...
# Every value is PPOConfig's default (hexdesign/rl/config.py); the other presets state what differs.
defaults:
  - /schema/ppo/ppo@_here_
  - _self_
