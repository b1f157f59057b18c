# First-order lag on rotor speed (paper default): dn/dt = (u - n) / tau. Speed limits live in airframe/.
defaults:
  - /schema/motor/motor@_here_
  - _self_

kind: first_order
