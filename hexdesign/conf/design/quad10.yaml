# 10-D mirrored quadrotor encoding: motors 1 (front) and 2 (rear); 4 mirrors 1, 3 mirrors 2.
defaults:
  - /schema/design/encoding@_here_
  - _self_

name: quad10
pairs:
  - {r_m: [0.119, 0.25], theta_deg: [-72, 72], phi_deg: [0, 90], alpha_deg: [-90, 90], gamma_deg: [0, 360]}
  - {r_m: [0.119, 0.25], theta_deg: [-72, 72], phi_deg: [90, 180], alpha_deg: [-60, 60], gamma_deg: [0, 360]}
