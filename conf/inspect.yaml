# hexdesign-inspect: one airframe's geometry, mass properties and capabilities.
defaults:
  - inspect_schema
  - design: planar
  - airframe: default
  - _self_

repair_seed: 0
envelope_directions: 72

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
