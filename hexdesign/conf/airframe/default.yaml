# Airframe constants (DESIGN.md §5). SI units; every value is overridable, e.g. airframe.k_f=2.5e-5.
defaults:
  - /schema/airframe/airframe@_here_
  - _self_

cage_size_m: [0.09, 0.06, 0.09]     # electronics cage box (x, y, z), paper
cage_mass_kg: 0.324                 # cage + battery + electronics, solid-box inertia
motor_mass_kg: 0.013                # motor + propeller + duct, point mass
arm_density_kg_per_m: 0.023         # arms: thin rods, cage surface -> motor
propeller_diameter_m: 0.075         # HQProp Duct-T75
propeller_margin_m: 0.001           # repair cylinder radius = r_p + margin
airflow_length_factor: 4.0          # repair cylinder length = factor * r_p (2 diameters)
k_f: 2.308e-5                       # thrust = k_f * n^2, n in rev/s
c_q: 0.01                           # spin drag torque = c_q * thrust (m)
speed_min_rps: 83.0
speed_max_rps: 400.0
mass_override:                      # CAD values replace the estimates when set
  file: null                        # YAML/JSON with mass_kg, com_m, inertia_kgm2 (fields here win)
  mass_kg: null
  com_m: null
  inertia_kgm2: null
