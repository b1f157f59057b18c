# @package _global_
# The optimizer on the analytic objective (seconds on a CPU): Sobol -> GP -> CMA-ES (hexdesign/conf/optimizer/analytic.yaml);
# another optimizer group on the command line replaces those stages: experiment=analytic optimizer=tpe optimizer.study_name=analytic_tpe optimizer.stages.0.budget=60.
defaults:
  - override /objective: analytic
  - override /tracking: none
  - override /optimizer: analytic

reference_design: null
optimizer:
  study_name: analytic
  storage: sqlite:///outputs/analytic.db
