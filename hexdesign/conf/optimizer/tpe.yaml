# One stage: tpe search over the whole budget.
defaults:
  - /schema/optimizer/optimizer@_here_
  - _self_

stages:
  - {name: tpe, kind: tpe, budget: 1000, patience: 0, n_startup: 32, seed: 0}
