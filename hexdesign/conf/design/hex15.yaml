# The paper's 15-D mirrored hexarotor encoding (DESIGN.md §4). Give the point: design.xi=[...15 values in [0,1]]
defaults:
  - /schema/design/encoding@_here_
  - _self_

name: hex15
pairs:
  - {r_m: [0.119, 0.25], theta_deg: [-72, 72], phi_deg: [0, 60], alpha_deg: [-90, 90], gamma_deg: [0, 360]}
  - {r_m: [0.119, 0.25], theta_deg: [-72, 72], phi_deg: [60, 120], alpha_deg: [-60, 60], gamma_deg: [0, 360]}
  - {r_m: [0.119, 0.25], theta_deg: [-72, 72], phi_deg: [120, 180], alpha_deg: [-60, 60], gamma_deg: [0, 360]}
