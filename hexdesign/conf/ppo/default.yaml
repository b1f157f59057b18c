# PPO (DESIGN.md §9): the authors' rl_games settings, with the curriculum moved later and a value
# normalizer that follows the returns: with DESIGN.md's curriculum (ppo=design) 24 of 24 H100 runs hover
# on task B, with these 6 of 8 learn (BENCHMARKS.md). Any field: ppo.lr=1e-4, ppo.envs_per_seed=4096, ...
defaults:
  - /schema/ppo/ppo@_here_
  - _self_

envs_per_seed: 8192
horizon: 16
minibatch_size: 16384
update_epochs: 4
hidden: [64, 64, 64]
lr: 3.0e-4
kl_target: 0.008
kl_schedule: minibatch   # rl_games 'legacy'; 'epoch' adapts once per pass over the rollout
gamma: 0.995
gae_lambda: 0.95
clip: 0.2
value_clip: 0.2
value_coef: 2.0
entropy_coef: 0.0
bounds_coef: 1.0e-4
max_grad_norm: 1.0
obs_clip: 5.0
normalize_value: true
value_norm_ema: 0.05     # each epoch's returns weigh at least 5 % (0: all-time statistics, rl_games)
value_norm_preserve: false  # PopArt: the critic's predictions survive each normalizer update
curriculum_start: 300     # c = clip((epoch - 300) / 1200, 0, 1); DESIGN.md §8: 100 and 400
curriculum_length: 1200
stagger_episodes: false   # true: episodes start at random steps, out of phase across environments
smooth_temporal_coef: 0.0
smooth_spatial_coef: 0.0
fused_adam: true          # torch's fused Adam kernel (false: the foreach implementation; BENCHMARKS.md times both)
cuda_graph: true          # on CUDA: each minibatch update replays one CUDA graph
rollout_cuda_graph: true  # on CUDA: each rollout's control steps (policy + simulation) replay one CUDA graph
