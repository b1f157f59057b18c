# @package _global_
# One study over the GPUs of one machine: a worker process per GPU (joblib), each job pinned to its
# GPU through sim.device, one optuna storage and one MLflow store (the sweeper's):
#   hexdesign-optimize -m --config-dir sweeps +sweep=optimize_multigpu experiment=paper_task_b evaluation=quick
# For 8 GPUs: hydra.sweeper.devices='[cuda:0,...,cuda:7]' hydra.launcher.n_jobs=8 optimizer.batch_size=8.
# jobs_per_device=2 (with batch_size and n_jobs doubled) shares each GPU between two evaluations.
defaults:
  - override /hydra/sweeper: hexdesign
  - override /hydra/launcher: joblib

optimizer:
  batch_size: 4
sim:
  device: cuda
hydra:
  sweeper:
    devices: [cuda:0, cuda:1, cuda:2, cuda:3]
    jobs_per_device: 1
  launcher:
    n_jobs: 4
    backend: loky
  sweep:
    dir: outputs/multirun/${optimizer.study_name}/${now:%Y-%m-%d_%H-%M-%S}
