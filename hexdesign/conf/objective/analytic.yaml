# A cheap analytic stand-in for the trained objective, for tests of the optimizer logic alone.
defaults:
  - /schema/objective/objective@_here_
  - _self_

kind: analytic
optimum: 0.7
infeasible_below: 0.05
nan_above: 2.0
raise_above: 2.0
delay_s: 0.0
