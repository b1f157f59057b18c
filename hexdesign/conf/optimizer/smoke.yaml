# The stages of experiment=smoke (the README's main job, 2 CPU cores): 2 Sobol starts and 1 GP
# suggestion, then one CMA-ES generation of 2, every one a design that hovers (feasible_only; five
# trainings of about 110 s on 2 cores, since every design now trains); at the protocol's
# boundary (150 of 300 epochs) successive halving stops the designs ranking in the lower half so far.
# An optimizer group on the command line replaces it.
defaults:
  - /schema/optimizer/optimizer@_here_
  - _self_

stages:
  - {name: bo, kind: gp, budget: 3, patience: 0, n_startup: 2, seed: 0, pruner: successive_halving, reduction_factor: 2}
  - {name: cmaes, kind: cmaes, budget: 2, patience: 0, sigma0: 0.25, popsize: 2, seed: 0, pruner: successive_halving, reduction_factor: 2}
