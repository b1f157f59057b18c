# task B, forward flight with sudden avoidance (paper §III-C): gates every 0.25 m; with probability
# Pr a lateral jump of +-U[0.5, 0.7] m and U[-0.1, 0.1] m vertically. +25 % variants are overrides:
#   task.jump_probability=0.0625   task.jump_lateral_m=[0.625,0.875]   task.jump_vertical_m=[-0.125,0.125]
# Every other value is TaskConfig's default (hexdesign/sim/config.py): task B is the schema's default task.
defaults:
  - /schema/task/task@_here_
  - _self_

name: task_b
