# Baseline: multidirectional, after Rajappa et al. 2015 (paper's table of baseline motor poses).
# r_m is the motors' distance from the body origin; arm_length_m (mean arm length) overrides it.
defaults:
  - /schema/design/baseline@_here_
  - _self_

name: rajappa
motors:
  - {phi_deg: 30, theta_deg: 0, alpha_deg: 17, gamma_deg: 67}
  - {phi_deg: 90, theta_deg: 0, alpha_deg: 17, gamma_deg: 307}
  - {phi_deg: 150, theta_deg: 0, alpha_deg: 17, gamma_deg: 187}
  - {phi_deg: 210, theta_deg: 0, alpha_deg: 17, gamma_deg: 353}
  - {phi_deg: 270, theta_deg: 0, alpha_deg: 17, gamma_deg: 233}
  - {phi_deg: 330, theta_deg: 0, alpha_deg: 17, gamma_deg: 113}
