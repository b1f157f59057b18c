defaults:
  - /schema/sim/sim@_here_
  - _self_

device: cpu               # cpu or cuda
dt_s: 0.01                # 100 Hz physics and control, one physics step per action
max_body_rate_rad_s: 64.0 # body-rate clamp (Isaac Gym's default max angular velocity)
cuda_graph: true          # replay each step as a CUDA graph on GPUs
fast_math: true           # CUDA approximate math in the step kernel (CPU builds are unaffected)
block_dim: 256            # CUDA threads per block
