# hexdesign-fit-motor data=<log.csv>: the second-order rotor model (paper §V) fitted to a flight log.
defaults:
  - fit_motor_schema
  - airframe: default
  - _self_

plot_series: 4

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
