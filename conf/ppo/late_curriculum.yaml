# DESIGN.md's PPO with the curriculum moved later and a value normalizer that follows the current
# returns and rescales the critic when it moves (PopArt): the candidate way out of the hover trap on
# task B (BENCHMARKS.md, "The hover trap"). With the default curriculum, c = 1 by the time the policy
# stops crashing, and the only term that pulls towards the gate is gone; here c runs from epoch 300 to
# 1,500, inside the paper's 4,800 epochs.
defaults:
  - default
  - _self_

curriculum_start: 300
curriculum_length: 1200
value_norm_ema: 0.05
value_norm_preserve: true   # PopArt: the fast-moving value scale keeps the critic's predictions
