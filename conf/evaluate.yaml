# hexdesign-evaluate: train a controller for one airframe (sequential halving) and measure its task performance.
defaults:
  - evaluate_schema
  - design: planar
  - airframe: default
  - task: task_b
  - motor: first_order
  - sim: default
  - ppo: default
  - evaluation: paper
  - _self_

repair_seed: 0
baseline_episodes: 1024   # untrained (zero-action) reference measured in the same run

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
