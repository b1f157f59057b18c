# sim=aerial_gym with Aerial Gym's random pushes on (config/robot_config/base_quad_config.py, class disturbance:
# prob_apply_disturbance 0.02, max_force_and_torque_disturbance [0.75 x3 N, 0.004 x3 N m], body frame).
defaults:
  - aerial_gym
  - _self_

disturbance:
  probability: 0.02
  force_n: [0.75, 0.75, 0.75]
  torque_nm: [0.004, 0.004, 0.004]
