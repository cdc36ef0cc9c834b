# Simulation truth of the virtual rig: the parabolic leaf spring in the spring-only setup.
# Read only by rigdaq.sim (never by calibration or acquisition), so a calibration on virtual-rig
# data can discover that a record in calibration/ is wrong. Plain numbers are SI; compression negative.
# Sources: Kat (2012), as restated in shared/THESIS-DIGEST.md; docs/virtual-rig.md explains each value.
seed: 20120202

spring:
  # EPLS elastic-linear (digest section 4): the thesis models the parabolic spring with the
  # elastic-linear formulation, as its loop is much smaller and its transition rapid. The values
  # are shaped like the thesis's (a small loop: kUL close to kL), not measured ones.
  model: elastic-linear
  k: 3.2e+6       # solid beam [N/m]
  kL: 1.10e+6     # layered, loading [N/m]
  kUL: 1.02e+6    # layered, unloading [N/m]

suspension:
  lf: 510 mm     # axle seat to front hanger, Table 2.1 "Normal"
  lr: 478 mm     # axle seat to rear hanger
  longitudinal: true   # Eq 4.5 / 4.6 (model 2); false = vertical only (Eq 4.1 / 4.2)

actuator:
  time_constant: 15 ms     # first-order servo lag (about 10 Hz closed-loop bandwidth)
  rate_limit: 250 mm/s     # servo-valve flow limit
  stroke: [-125 mm, 125 mm]  # end stops
  heartbeat_timeout: 50 ms # trip when the SETPOINT heartbeat stops changing this long
  counter_timeout: 100 ms  # trip when, in run mode, the setpoint counter stops advancing
  displacement_noise: 1 um      # rms of the displacement transducer
  force_noise: 5 N              # rms of the actuator load cell ("spring force")

bridge:
  type: full-poisson
  gauge_factor: 2.1
  poisson: 0.3
  noise: 2.0e-7          # rms bridge-ratio noise [V/V] per sample (about 3 N per cell)
  overload: 8.0e-3       # |ratio| above this sets the overload bit [V/V]

six_axis:
  front:
    geometry: {d1: 45 mm, d2: 35 mm, d3: 82.5 mm}   # App. A.2 symmetric build
    point: [-0.0057, -0.00108, 0.085]               # Table A.8, case 1 (vertical) [m]
    cells: [L1, L2, L3, L4, L5, L6]                 # X1, X2, Y, Z1, Z2, Z3
  rear:
    geometry: {d1: 45 mm, d2: 35 mm, d3: 82.5 mm}
    point: [-0.00465, 0.00327, 0.085]               # Table A.9, case 1 [m]
    cells: [L7, L8, L9, L10, L12, L13]

# True modulus (Table A.3) and area (Table A.1) of every cell; L1 has no measured area (10 x 10 mm
# nominal), L11 no calibrated modulus (the Table A.3 mean). zero_offset: unstrained bridge ratio
# [V/V], removed by the tare.
cells:
  L1:  {youngs_modulus: 207.09 GPa, area: 1.0000e-04,  zero_offset: 1.8e-5}
  L2:  {youngs_modulus: 192 GPa,    area: 1.0754e-04,  zero_offset: -7.0e-6}
  L3:  {youngs_modulus: 200.41 GPa, area: 1.0421e-04,  zero_offset: 3.1e-5}
  L4:  {youngs_modulus: 211.54 GPa, area: 9.6040e-05,  zero_offset: -2.2e-5}
  L5:  {youngs_modulus: 211.34 GPa, area: 9.6140e-05,  zero_offset: 5.0e-6}
  L6:  {youngs_modulus: 208.4 GPa,  area: 9.7510e-05,  zero_offset: -1.4e-5}
  L7:  {youngs_modulus: 210 GPa,    area: 9.8510e-05,  zero_offset: 2.6e-5}
  L8:  {youngs_modulus: 211.5 GPa,  area: 9.4960e-05,  zero_offset: -3.3e-5}
  L9:  {youngs_modulus: 211 GPa,    area: 9.7120e-05,  zero_offset: 9.0e-6}
  L10: {youngs_modulus: 210.4 GPa,  area: 9.7520e-05,  zero_offset: -1.1e-5}
  L11: {youngs_modulus: 208 GPa,    area: 9.9000e-05,  zero_offset: 0.0}
  L12: {youngs_modulus: 211 GPa,    area: 9.5450e-05,  zero_offset: 1.5e-5}
  L13: {youngs_modulus: 211.35 GPa, area: 9.4870e-05,  zero_offset: -2.7e-5}
