# @package _global_
# The paper's study for task B on a GPU: BO (<= 750, Sobol start) then CMA-ES (<= 250), paper evaluation.
# Only group choices (`override`): a group named on the command line (evaluation=quick) replaces the
# preset's choice whole; the preset names the study and its storage.
defaults:
  - override /task: task_b
  - override /evaluation: paper
  - override /optimizer: bo_cmaes
  - override /sim: cuda

optimizer:
  study_name: paper_task_b
  storage: sqlite:///outputs/paper_task_b.db
