# One stage: sobol search over the whole budget.
defaults:
  - /schema/optimizer/optimizer@_here_
  - _self_

batch_size: 1
study_name: hexdesign
storage: sqlite:///outputs/optuna.db
stages:
  - {name: sobol, kind: sobol, budget: 1000, patience: 0, n_startup: 0, seed: 0}
