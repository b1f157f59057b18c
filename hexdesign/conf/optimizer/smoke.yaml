# The stages of experiment=smoke (the README's main job, 2 CPU cores): 2 Sobol starts and 2 GP
# suggestions, then 4 CMA-ES, every one a design that hovers (feasible_only); at the protocol's
# boundary (150 of 300 epochs) successive halving stops the designs ranking in the lower half so far.
# An optimizer group on the command line replaces it.
defaults:
  - /schema/optimizer/optimizer@_here_
  - _self_

stages:
  - {name: bo, kind: gp, budget: 4, patience: 0, n_startup: 2, seed: 0, pruner: successive_halving, reduction_factor: 2}
  - {name: cmaes, kind: cmaes, budget: 4, patience: 0, sigma0: 0.25, popsize: 4, seed: 0, pruner: successive_halving, reduction_factor: 2}
