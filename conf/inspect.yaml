# hexdesign-inspect: one airframe's geometry, mass properties and capabilities.
defaults:
  - inspect_schema
  - design: planar
  - airframe: default
  - _self_

repair_seed: 0
envelope_directions: 72
