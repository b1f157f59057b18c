# A cheap analytic stand-in for the trained objective, for tests of the optimizer logic alone.
defaults:
  - objective_schema
  - _self_

kind: analytic
optimum: 0.7
infeasible_below: 0.05
nan_above: 2.0
raise_above: 2.0
delay_s: 0.0
