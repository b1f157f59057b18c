# task B, forward flight with sudden avoidance (paper §III-C): gates every 0.25 m; with probability
# Pr a lateral jump of +-U[0.5, 0.7] m and U[-0.1, 0.1] m vertically. +25 % variants are overrides:
#   task.jump_probability=0.0625   task.jump_lateral_m=[0.625,0.875]   task.jump_vertical_m=[-0.125,0.125]
defaults:
  - /schema/task/task@_here_
  - _self_

name: task_b
gate_size_m: 0.5
gate_spacing_m: 0.25
lateral_m: [0.0, 0.0]
vertical_m: [0.0, 0.0]
jump_probability: 0.05
jump_lateral_m: [0.5, 0.7]
jump_vertical_m: [-0.1, 0.1]
episode_s: 5.0
init_x_m: [-1.0, -0.5]
init_y_m: [-0.5, 0.5]
init_z_m: [-0.5, 0.5]
init_yaw_deg: 30.0
init_speed_mps: 0.2
init_rate_deg_s: 11.46
crash_tilt_deg: 135.0
c_crash_min: 1.0   # 0 = the paper's literal crash weight c (falls into a hover trap, DESIGN.md §8)
