# Second-order rotor model with a rate limiter (paper §V): n'' = wn^2 (u - n) - 2 zeta wn n', |n'| <= rate limit.
# hexdesign-fit-motor writes a file like this one with values fitted to a flight log.
defaults:
  - /schema/motor/motor@_here_
  - _self_

kind: second_order
wn_rad_s: 40.0
zeta: 0.9
rate_limit_rps_per_s: 6000.0
