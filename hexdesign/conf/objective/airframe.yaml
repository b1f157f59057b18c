defaults:
  - /schema/objective/objective@_here_
  - _self_

kind: airframe
