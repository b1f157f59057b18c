# An easier task for CPU smoke runs (named and documented, not the paper's): task B's spacing and
# rules with 1.5 m gates in a straight line (no jumps) and a start closer to the first gate.
# With the default PPO the smoke evaluation learns it in 3 of 3 seed sets (BENCHMARKS.md).
defaults:
  - task_b
  - _self_

name: smoke
gate_size_m: 1.5
jump_probability: 0.0
init_x_m: [-0.6, -0.4]
