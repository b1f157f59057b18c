# An easier task for CPU smoke runs (named and documented, not the paper's): task B's spacing and
# rules with 1.5 m gates in a straight line (no jumps) and a start closer to the first gate.
# PPO leaves the hover trap here in some runs and not in others (BENCHMARKS.md: 1 of 7 recorded smoke runs learned).
defaults:
  - task_b
  - _self_

name: smoke
gate_size_m: 1.5
jump_probability: 0.0
init_x_m: [-0.6, -0.4]
