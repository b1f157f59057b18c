# PPO with the CAPS action-smoothing loss (Mysore et al. 2021; paper §V): temporal and spatial terms.
defaults:
  - default
  - _self_

smooth_temporal_coef: 0.5
smooth_spatial_coef: 0.5
