defaults:
  - objective_schema
  - _self_

kind: airframe
