# The paper's simulator as it most likely was: Aerial Gym (ntnu-arl/aerial_gym_simulator, read at f0d0f05) on
# Isaac Gym/PhysX. Use with motor=aerial_gym for its motor model. Sources are files of that repository.
defaults:
  - /schema/sim/sim@_here_
  - _self_

device: cpu               # cpu or cuda
dt_s: 0.01                # config/sim_config/base_sim_config.py: dt 0.01, substeps 1; empty_env: 1 physics step per env step
max_body_rate_rad_s: 100.0  # robot_asset.max_angular_velocity = 100.0 in every robot config (PhysX clamp)
cuda_graph: true
fast_math: true
block_dim: 256
action_latency_steps: 0   # no action delay in its base multirotor step (robots/base_multirotor.py)
damping:                  # robot_asset.linear_damping = angular_damping = 0.01 (tinyprop_config.py, base_quad_config.py), PhysX 1 - dt c
  linear_per_s: 0.01
  angular_per_s: 0.01
drag:                     # class damping: all four body-axis drag coefficients 0.0 (simulate_drag)
  linear_n_s_per_m: [0.0, 0.0, 0.0]
  quadratic_n_s2_per_m2: [0.0, 0.0, 0.0]
  angular_linear_nm_s: [0.0, 0.0, 0.0]
  angular_quadratic_nm_s2: [0.0, 0.0, 0.0]
disturbance:              # disturbance.enable_disturbance = False in the robot configs (sim=aerial_gym_disturbance turns it on)
  probability: 0.0
  force_n: [0.0, 0.0, 0.0]
  torque_nm: [0.0, 0.0, 0.0]
obs_noise:                # none in the base position tasks (sim=aerial_gym_sim2real_noise: its sim-to-real task's sigmas)
  gate_m: 0.0
  attitude_rad: 0.0
  vel_mps: 0.0
  rate_rad_s: 0.0
randomization:            # tinyprop: motor_time_constant_*_min == _max and motor_thrust_constant_min == _max: nothing drawn
  mass_scale: [1.0, 1.0]
  inertia_scale: [1.0, 1.0]
  k_f_scale: [1.0, 1.0]
  c_q_scale: [1.0, 1.0]
  motor_tau_scale: [1.0, 1.0]
  latency_extra_steps: [0, 0]
