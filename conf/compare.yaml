# hexdesign-compare compare=<preset>: the optimized airframe against the baselines (paper §IV).
defaults:
  - compare_schema@compare
  - compare: paper
  - _self_
