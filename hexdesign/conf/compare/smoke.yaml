# CPU smoke of the whole comparison (minutes): tiny trainings on the smoke task, both figures and tables.
name: smoke
# a fixed design vector (no study needed), named as such in every table and figure
optimized: {encoding: hex15, xi: [0.2, 0.5, 0.5, 0.55, 0.5, 0.2, 0.5, 0.5, 0.45, 0.5, 0.2, 0.5, 0.5, 0.5, 0.5], study: null, storage: null, name: fixed_xi}
baselines: [planar, franchi]
match_arm_length: true
tasks: [smoke, task_b]
variants: [default, smooth]
ppo_overrides: [envs_per_seed=256, minibatch_size=1024]
repeats: 2
cross_task: true
measure_episodes: 64
sensitivity: {enabled: true, task: task_b, fields: [jump_probability, jump_lateral_m], scales: [1.0, 1.25]}
sim: {device: cpu}
evaluation: {name: smoke_compare, seeds: 1, epochs: [20], keep: [1], ranking_episodes: 16, final_episodes: 64}
tracking: {enabled: true, tracking_uri: "sqlite:///outputs/mlflow.db", artifact_root: outputs/mlartifacts, experiment: hexdesign}
