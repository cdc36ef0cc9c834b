# Simulation truth: the multi-leaf spring as a stick-slip blade stack (rigdaq.sim.springs), not an
# EPLS, so that the characterisation programme meets real model error (docs/characterise.md).
# Everything but the spring is the same as multileaf.sim.yaml; plain numbers are SI.
seed: 20120101

spring:
  model: stick-slip
  blades: ../../springs/multileaf.yaml   # 8 blades: 7 sliding interfaces
  # Layered beam (every interface slipping) from the blade stack, Kat (2012) App. B, no
  # clamping (the assumption that matched the measured spring): `rigdaq stiffness
  # springs/multileaf.yaml` gives 1312.4 kN/m (tests/sim/test_springs.py keeps them equal).
  k_layered: 1.3124e+6
  k_stick: 4.5e+6          # stuck stack right after a reversal (the EPLS k of the thesis spring)
  interfaces: 7
  friction: 0.1            # slip force of all interfaces per unit layered force
  preload: 400 N           # slip force at zero load (U-bolt clamp)

suspension:
  lf: 510 mm
  lr: 478 mm
  longitudinal: true
  friction: 0.05           # Coulomb coefficient at the hanger contacts (rigdaq.sim.hangers)

actuator:
  time_constant: 15 ms
  rate_limit: 250 mm/s
  stroke: [-125 mm, 125 mm]
  heartbeat_timeout: 50 ms
  counter_timeout: 100 ms
  displacement_noise: 1 um
  force_noise: 5 N

bridge:
  type: full-poisson
  gauge_factor: 2.1
  poisson: 0.3
  noise: 2.0e-7
  overload: 8.0e-3

six_axis:
  front:
    geometry: {d1: 45 mm, d2: 35 mm, d3: 82.5 mm}
    point: [-0.0057, -0.00108, 0.085]
    cells: [L1, L2, L3, L4, L5, L6]
  rear:
    geometry: {d1: 45 mm, d2: 35 mm, d3: 82.5 mm}
    point: [-0.00465, 0.00327, 0.085]
    cells: [L7, L8, L9, L10, L12, L13]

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
