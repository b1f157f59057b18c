# The analytic objective read at halving boundaries (FidelityAnalytic): multi-fidelity studies without a GPU.
defaults:
  - /schema/objective/objective@_here_
  - _self_

kind: fidelity
