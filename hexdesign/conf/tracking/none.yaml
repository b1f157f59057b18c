defaults:
  - /schema/tracking/tracking@_here_
  - _self_

enabled: false
