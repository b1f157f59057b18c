# sim=aerial_gym with the observation noise of Aerial Gym's sim-to-real task
# (task/position_setpoint_task_sim2real_end_to_end: sigma 1 mm position, pi/1032 rad per Euler angle,
# 2 mm/s velocity, 0.001 rad/s body rates; here the attitude sigma is per body axis of a small rotation).
defaults:
  - aerial_gym
  - _self_

obs_noise:
  gate_m: 0.001
  attitude_rad: 0.003044  # pi / 1032
  vel_mps: 0.002
  rate_rad_s: 0.001
