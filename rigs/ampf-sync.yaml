# Example rig (docs/amplifiers.md): the multi-leaf spring-only rig with float32 strain amplifiers released by SYNC.
# rigdaq rig file (schema rig/1; format in README 'File formats'). Units SI unless a unit is written.
rigdaq: rig/1
name: ampf-sync
description: "multi-leaf spring-only rig read by float32 strain amplifiers (ue) released by a SYNC frame without data (docs/amplifiers.md)"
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
    rig:
      interface: virtual
      channel: rigdaq
      bitrate: 1 Mbit/s
      fd: false
      dbc: ampf.dbc
      framing:                          # each sample: the frames after one SYNC (id 0x80)
        AMPF_1: {sync: SYNC}
        AMPF_2: {sync: SYNC}
        AMPF_3: {sync: SYNC}
        AMPF_4: {sync: SYNC}
        AMPF_5: {sync: SYNC}
        AMPF_6: {sync: SYNC}
        ACTUATOR_FB: {sync: SYNC}
  channels:                             # which DBC signal feeds which cell or channel
    L1: {bus: rig, message: AMPF_1, signal: strain_a}
    L2: {bus: rig, message: AMPF_1, signal: strain_b}
    L3: {bus: rig, message: AMPF_2, signal: strain_a}
    L4: {bus: rig, message: AMPF_2, signal: strain_b}
    L5: {bus: rig, message: AMPF_3, signal: strain_a}
    L6: {bus: rig, message: AMPF_3, signal: strain_b}
    L7: {bus: rig, message: AMPF_4, signal: strain_a}
    L8: {bus: rig, message: AMPF_4, signal: strain_b}
    L9: {bus: rig, message: AMPF_5, signal: strain_a}
    L10: {bus: rig, message: AMPF_5, signal: strain_b}
    L12: {bus: rig, message: AMPF_6, signal: strain_a}
    L13: {bus: rig, message: AMPF_6, signal: strain_b}
    displacement: {bus: rig, message: ACTUATOR_FB, signal: displacement}
    actuator_force: {bus: rig, message: ACTUATOR_FB, signal: force}
  setpoint: {bus: rig, message: SETPOINT, rate: 500 Hz}
