# A cheap analytic stand-in for the trained objective, for tests of the optimizer logic alone.
defaults:
  - /schema/objective/objective@_here_
  - _self_

kind: analytic
