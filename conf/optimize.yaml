# hexdesign-optimize: search the design space for the airframe with the best learned task performance.
defaults:
  - optimize_schema
  - _self_
  - design: hex15
  - airframe: default
  - task: task_b
  - motor: first_order
  - sim: default
  - ppo: default
  - evaluation: quick
  - optimizer: bo_cmaes
  - objective: airframe
  - tracking: mlflow
  - experiment: null   # presets in conf/experiment/ (smoke, paper_task_a, paper_task_b, analytic)

reference_design: planar
repair_seed: 0
heartbeat_s: 60

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
