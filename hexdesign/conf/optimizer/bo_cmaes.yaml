# The paper's two stages (§III-F): BO (scrambled Sobol start, then optuna's GP sampler), then
# CMA-ES (cma package) from the best point so far. Budgets are the paper's; patience is ours.
defaults:
  - /schema/optimizer/optimizer@_here_
  - _self_

stages:
  - {name: bo, kind: gp, budget: 750, patience: 150, n_startup: 32, seed: 0}
  - {name: cmaes, kind: cmaes, budget: 250, patience: 100, sigma0: 0.25, popsize: 0, seed: 0}
