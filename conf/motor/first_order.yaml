# First-order lag on rotor speed (paper default): dn/dt = (u - n) / tau. Speed limits live in airframe/.
defaults:
  - motor_schema
  - _self_

kind: first_order
tau_up_s: 0.047
tau_down_s: 0.047
