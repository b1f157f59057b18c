# @package _global_
# A design study whose evaluations run as Slurm jobs (one GPU each), q = 8 at a time:
#   hexdesign-optimize -m --config-dir sweeps +sweep=optimize_slurm experiment=paper_task_b hydra.launcher.partition=<yours>
# The sweeper (this process) keeps the optuna study and MLflow; use a storage every node can reach, e.g.
#   optimizer.storage=postgresql://user@dbhost/hexdesign tracking.tracking_uri=postgresql://user@dbhost/mlflow
defaults:
  - override /hydra/sweeper: hexdesign
  - override /hydra/launcher: submitit_slurm

optimizer:
  batch_size: 8
sim:
  device: cuda
hydra:
  launcher:
    gpus_per_node: 1
    tasks_per_node: 1
    cpus_per_task: 8
    mem_gb: 32
    timeout_min: 120
    array_parallelism: 8
    partition: null
  sweep:
    dir: outputs/multirun/${optimizer.study_name}/${now:%Y-%m-%d_%H-%M-%S}
