# task A, forward flight with smooth steering (paper §III-C): gates every 0.5 m, dy ~ U[-0.25, 0.25].
defaults:
  - task_b
  - _self_

name: task_a
gate_spacing_m: 0.5
lateral_m: [-0.25, 0.25]
jump_probability: 0.0
