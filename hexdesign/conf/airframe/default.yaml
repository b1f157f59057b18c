# Airframe constants (DESIGN.md §5). SI units; every value is overridable, e.g. airframe.k_f=2.5e-5.
# Every value is AirframeConstants' default (hexdesign/design/airframe.py).
defaults:
  - /schema/airframe/airframe@_here_
  - _self_
