# Domain randomization for sim-to-real (paper §V, issue 20): the baselines trained with and without it, both
# measured on the same airframes with mass, inertia, k_f and c_q scaled by -20 % .. +20 % (task B, GPU).
# Ranges: +-10 % mass, inertia, k_f and motor tau, +-20 % c_q, 0-2 steps of extra latency (20 ms at 100 Hz).
name: randomization
optimized: {encoding: hex15, xi: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5], study: null, storage: null, name: centre}
baselines: [planar, franchi]
match_arm_length: false
tasks: [task_b]
variants: [default, default+dr]
ppo_overrides: []
repeats: 2
cross_task: false
measure_episodes: 4096
sensitivity: {enabled: true, task: task_b, fields: [], airframe_fields: [mass, inertia, k_f, c_q], scales: [0.8, 0.9, 1.0, 1.1, 1.2]}
sim:
  device: cuda
  randomization:
    mass_scale: [0.9, 1.1]
    inertia_scale: [0.9, 1.1]
    k_f_scale: [0.9, 1.1]
    c_q_scale: [0.8, 1.2]
    motor_tau_scale: [0.9, 1.1]
    latency_extra_steps: [0, 2]
evaluation: {name: quick, seeds: 4, epochs: [1200], keep: [1], ranking_episodes: 2048, final_episodes: 8192}
tracking: {enabled: true, tracking_uri: "sqlite:///outputs/mlflow.db", artifact_root: outputs/mlartifacts, experiment: hexdesign}
