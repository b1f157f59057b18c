# @package _global_
# The same through submitit's local executor (a stand-in for Slurm on one machine):
#   hexdesign-optimize -m --config-dir sweeps +sweep=optimize_local experiment=analytic
defaults:
  - override /hydra/sweeper: hexdesign
  - override /hydra/launcher: submitit_local

optimizer:
  batch_size: 3
hydra:
  launcher:
    timeout_min: 30
    cpus_per_task: 1
    nodes: 1
  sweep:
    dir: outputs/multirun/${optimizer.study_name}/${now:%Y-%m-%d_%H-%M-%S}
