# CMA-ES alone, started from the centre of the design space (or the study's best point on resume).
defaults:
  - /schema/optimizer/optimizer@_here_
  - _self_

stages:
  - {name: cmaes, kind: cmaes, budget: 1000, patience: 0, sigma0: 0.25, popsize: 0, seed: 0}
