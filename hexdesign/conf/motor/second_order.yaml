# Second-order rotor model with a rate limiter (paper §V): n'' = wn^2 (u - n) - 2 zeta wn n', |n'| <= rate limit.
# hexdesign-fit-motor writes a file like this one with values fitted to a flight log.
defaults:
  - /schema/motor/motor@_here_
  - _self_

kind: second_order
