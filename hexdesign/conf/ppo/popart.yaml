# The default PPO with a PopArt-style value normalizer: the critic's last layer is rescaled at each
# normalizer update so its predictions survive it. Kept CPU runs of 2,048 envs learning; at 8,192 envs
# on a GPU 4 of 8 seeds learned against 6 of 8 without it (BENCHMARKS.md).
defaults:
  - default
  - _self_

value_norm_preserve: true
