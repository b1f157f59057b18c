# An easier variant of task B for CPU smoke runs (named and documented, not the paper's task):
# 1 m gates and a start closer to the first gate, so that a few hundred CPU epochs learn to fly through.
defaults:
  - task_b
  - _self_

name: task_b_smoke
gate_size_m: 1.0
init_x_m: [-0.6, -0.4]
