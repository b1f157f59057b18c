# One stage: random search over the whole budget.
defaults:
  - /schema/optimizer/optimizer@_here_
  - _self_

stages:
  - {name: random, kind: random, budget: 1000, patience: 0, n_startup: 0, seed: 0}
