# hexdesign-fit-motor data=<log.csv>: the second-order rotor model (paper §V) fitted to a flight log.
defaults:
  - fit_motor_schema
  - airframe: default
  - _self_

plot_series: 4
