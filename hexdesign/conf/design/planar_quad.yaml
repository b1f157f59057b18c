# Baseline: planar quadrotor in the x configuration (motors at 45, 135, 225, 315 deg).
defaults:
  - /schema/design/baseline@_here_
  - _self_

name: planar_quad
motors:
  - {phi_deg: 45, theta_deg: 0, alpha_deg: 0, gamma_deg: 180}
  - {phi_deg: 135, theta_deg: 0, alpha_deg: 0, gamma_deg: 180}
  - {phi_deg: 225, theta_deg: 0, alpha_deg: 0, gamma_deg: 180}
  - {phi_deg: 315, theta_deg: 0, alpha_deg: 0, gamma_deg: 180}
