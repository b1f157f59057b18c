# The default simulator settings on the first CUDA device (the paper presets' choice).
defaults:
  - default
  - _self_

device: cuda
