# rigdaq rig file (schema rig/1; format in README 'File formats'). Units SI unless a unit is written.
rigdaq: rig/1
name: multileaf-spring-only
description: "multi-leaf leaf spring, spring-only setup (Kat 2012, Ch 2): actuator at the axle seat, a 6clc under each hanger"
spring: multi-leaf
setup: spring-only
hangers: {position: Normal}          # Table 2.1: front 510 mm, rear 478 mm from the axle; L = a + b
simulation: sim/multileaf.sim.yaml        # truth of the virtual rig (never read by acquisition)
calibration_dir: ../calibration
amplifier: {gauge_factor: 2.1, poisson: 0.3, bridge: full-poisson}
loadcells:
  front:
    geometry: {symmetric: {d1: 45 mm, d2: 35 mm, d3: 82.5 mm}}   # Kat (2012) App. A.2
    cells: {X1: L1, X2: L2, Y: L3, Z1: L4, Z2: L5, Z3: L6}
  rear:                                 # L11 has no calibrated modulus: kept spare
    geometry: {symmetric: {d1: 45 mm, d2: 35 mm, d3: 82.5 mm}}   # Kat (2012) App. A.2
    cells: {X1: L7, X2: L8, Y: L9, Z1: L10, Z2: L12, Z3: L13}
limits:
  cell_force: 5000 kgf                  # per uni-axial cell, the design load of App. A.1
  actuator_force: [-80 kN, 2 kN]          # the actuator force channel reads +-83.9 kN
  stroke: [-80 mm, 2 mm]   # spring-only: the spring cannot be pulled into tension
  velocity: 0.5 m/s
  acceleration: 20 m/s^2
  tracking_error: 5 mm                  # |setpoint - measured displacement|
can:
  sample_rate: 500 Hz                   # common sample clock of amplifiers and actuator
  buses:
    rig: {interface: virtual, channel: rigdaq, bitrate: 1 Mbit/s, fd: false, dbc: rigdaq.dbc}
  channels:                             # which DBC signal feeds which cell or channel
    L1: {bus: rig, message: BRIDGE_F1, signal: ch_a}
    L2: {bus: rig, message: BRIDGE_F1, signal: ch_b}
    L3: {bus: rig, message: BRIDGE_F2, signal: ch_a}
    L4: {bus: rig, message: BRIDGE_F2, signal: ch_b}
    L5: {bus: rig, message: BRIDGE_F3, signal: ch_a}
    L6: {bus: rig, message: BRIDGE_F3, signal: ch_b}
    L7: {bus: rig, message: BRIDGE_R1, signal: ch_a}
    L8: {bus: rig, message: BRIDGE_R1, signal: ch_b}
    L9: {bus: rig, message: BRIDGE_R2, signal: ch_a}
    L10: {bus: rig, message: BRIDGE_R2, signal: ch_b}
    L12: {bus: rig, message: BRIDGE_R3, signal: ch_a}
    L13: {bus: rig, message: BRIDGE_R3, signal: ch_b}
    displacement: {bus: rig, message: ACTUATOR_FB, signal: displacement}
    actuator_force: {bus: rig, message: ACTUATOR_FB, signal: force}
  setpoint: {bus: rig, message: SETPOINT, rate: 500 Hz}
