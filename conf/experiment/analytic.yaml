# @package _global_
# The optimizer on the analytic objective (seconds on a CPU): Sobol -> GP -> CMA-ES.
defaults:
  - override /objective: analytic
  - override /tracking: none

reference_design: null
optimizer:
  study_name: analytic
  storage: sqlite:///outputs/analytic.db
  stages:
    - {name: sobol, kind: sobol, budget: 8, patience: 0, seed: 0}
    - {name: bo, kind: gp, budget: 12, patience: 0, seed: 0}
    - {name: cmaes, kind: cmaes, budget: 24, patience: 0, sigma0: 0.2, popsize: 6, seed: 0}
