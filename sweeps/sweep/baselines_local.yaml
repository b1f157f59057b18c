# @package _global_
# The same sweep on this machine through submitit's local executor (a stand-in for Slurm):
#   hexdesign-evaluate -m --config-dir sweeps +sweep=baselines_local evaluation=smoke
defaults:
  - override /hydra/launcher: submitit_local

hydra:
  sweeper:
    params:
      design: planar,franchi,shen,rajappa
  launcher:
    timeout_min: 30
    cpus_per_task: 1
    tasks_per_node: 1
    nodes: 1
  sweep:
    dir: outputs/multirun/baselines_local/${now:%Y-%m-%d_%H-%M-%S}
