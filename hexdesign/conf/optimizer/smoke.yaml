# The stages of experiment=smoke (the README's main job, 2 CPU cores): 3 Sobol starts and 2 GP
# suggestions, then 4 CMA-ES. An optimizer group on the command line replaces it.
defaults:
  - /schema/optimizer/optimizer@_here_
  - _self_

stages:
  - {name: bo, kind: gp, budget: 5, patience: 0, n_startup: 3, seed: 0}
  - {name: cmaes, kind: cmaes, budget: 4, patience: 0, sigma0: 0.25, popsize: 4, seed: 0}
