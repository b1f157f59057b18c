# DESIGN.md §8/§9 literally: c from epoch 100 to 500 and all-time value statistics (rl_games). On task B
# 24 of 24 H100 runs end hovering (task performance 0, BENCHMARKS.md "hover trap"); kept to reproduce that.
defaults:
  - default
  - _self_

curriculum_start: 100
curriculum_length: 400
value_norm_ema: 0.0
