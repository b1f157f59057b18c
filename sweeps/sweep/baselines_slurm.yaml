# @package _global_
# Train and measure the four baselines on both tasks, one Slurm job (one GPU) each, through
# hydra-submitit-launcher:
#   hexdesign-evaluate -m --config-dir sweeps +sweep=baselines_slurm hydra.launcher.partition=<yours>
defaults:
  - override /hydra/launcher: submitit_slurm
  - override /evaluation: paper

sim:
  device: cuda
hydra:
  sweeper:
    params:
      design: planar,franchi,shen,rajappa
      task: task_a,task_b
  launcher:
    gpus_per_node: 1
    tasks_per_node: 1
    cpus_per_task: 8
    mem_gb: 32
    timeout_min: 60
    array_parallelism: 8
    partition: null
  sweep:
    dir: outputs/multirun/baselines/${now:%Y-%m-%d_%H-%M-%S}
