# Baseline: fully actuated, after Franchi et al. 2018 (paper's table of baseline motor poses).
# r_m is the motors' distance from the body origin; arm_length_m (mean arm length) overrides it.
defaults:
  - /schema/design/baseline@_here_
  - _self_

name: franchi
motors:
  - {phi_deg: 30, theta_deg: 0, alpha_deg: 42, gamma_deg: 240}
  - {phi_deg: 90, theta_deg: 0, alpha_deg: 42, gamma_deg: 60}
  - {phi_deg: 150, theta_deg: 0, alpha_deg: 42, gamma_deg: 0}
  - {phi_deg: 210, theta_deg: 0, alpha_deg: 42, gamma_deg: 180}
  - {phi_deg: 270, theta_deg: 0, alpha_deg: 42, gamma_deg: 120}
  - {phi_deg: 330, theta_deg: 0, alpha_deg: 42, gamma_deg: 300}
