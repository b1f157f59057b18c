# The stages of experiment=analytic (the optimizer alone, seconds on a CPU): Sobol -> GP -> CMA-ES with
# small budgets. An optimizer group on the command line replaces it (experiment=analytic optimizer=tpe optimizer.study_name=analytic_tpe optimizer.stages.0.budget=60).
defaults:
  - /schema/optimizer/optimizer@_here_
  - _self_

stages:
  - {name: sobol, kind: sobol, budget: 8, patience: 0, seed: 0}
  - {name: bo, kind: gp, budget: 12, patience: 0, seed: 0}
  - {name: cmaes, kind: cmaes, budget: 24, patience: 0, sigma0: 0.2, popsize: 6, seed: 0}
