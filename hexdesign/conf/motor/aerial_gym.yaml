# Aerial Gym's motor model for the paper's drone class (config/robot_config/tinyprop_config.py, motor_model_config;
# control/motor_model.py): first-order lag on rev/s (use_rps), tau 0.047 s up and down, use_discrete_approximation
# (rate (u - n)/(dt + tau)) integrated by RK4, every reset draws each motor's thrust ~ U[min_thrust, max_thrust]
# (reset_idx). Its max_thrust_rate 1e5 never binds here (|rate| <= 317 rev/s / 0.057 s). Its thrust constant
# 1.286e-5 N/(rev/s)^2 is an airframe constant: airframe.k_f=1.286e-5 (our default 2.308e-5).
defaults:
  - /schema/motor/motor@_here_
  - _self_

kind: first_order
tau_up_s: 0.047
tau_down_s: 0.047
discretization: discrete_rk4
reset: uniform_thrust
