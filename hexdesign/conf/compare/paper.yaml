# The paper's headline comparison on a GPU: 8 trainings per design, 32 starting policies each.
name: paper
optimized: {encoding: hex15, xi: null, study: paper_task_b, storage: "sqlite:///outputs/paper_task_b.db", name: optimized}
baselines: [planar, franchi, shen, rajappa]
match_arm_length: true
tasks: [task_a, task_b]
variants: [default]
ppo_overrides: []
repeats: 8
cross_task: true
measure_episodes: 40000
sensitivity: {enabled: true, task: task_b, fields: [jump_probability, jump_lateral_m, jump_vertical_m], scales: [1.0, 1.05, 1.10, 1.15, 1.20, 1.25]}
sim: {device: cuda}
evaluation: {name: paper32, seeds: 32, epochs: [800, 800, 3200], keep: [6, 4, 1], ranking_episodes: 4096, final_episodes: 40000}
tracking: {enabled: true, tracking_uri: "sqlite:///outputs/mlflow.db", artifact_root: outputs/mlartifacts, experiment: hexdesign}
