defaults:
  - tracking_schema
  - _self_

enabled: false
