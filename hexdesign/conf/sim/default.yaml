# The simulator as SimConfig's defaults (hexdesign/sim/config.py); set any field on the command line, e.g. sim.device=cuda.
defaults:
  - /schema/sim/sim@_here_
  - _self_
