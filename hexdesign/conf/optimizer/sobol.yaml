# One stage: sobol search over the whole budget.
defaults:
  - /schema/optimizer/optimizer@_here_
  - _self_

stages:
  - {name: sobol, kind: sobol, budget: 1000, patience: 0, n_startup: 0, seed: 0}
