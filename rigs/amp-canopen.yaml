# Example rig (docs/amplifiers.md): the multi-leaf spring-only rig read by two CANopen CiA 404-style nodes (rigs/amp404.eds).
# rigdaq rig file (schema rig/1; format in README 'File formats'). Units SI unless a unit is written.
rigdaq: rig/1
name: amp-canopen
description: "multi-leaf spring-only rig read by two CANopen CiA 404-style bridge nodes (6 inputs each, mV/V) in synchronous TPDOs after each SYNC (docs/amplifiers.md)"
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
  sample_rate: 500 Hz                   # common sample clock: one SYNC (COB-ID 0x080) a sample
  buses:
    rig:
      interface: virtual
      channel: rigdaq
      bitrate: 1 Mbit/s
      fd: false
      dbc: amp-canopen.dbc              # the actuator's frames and the SYNC
      canopen:                          # TPDO mapping read by SDO at start, NMT start and stop
        nodes:
          AMP1: {id: 1, eds: amp404.eds, heartbeat: 100 ms, heartbeat_timeout: 1 s}
          AMP2: {id: 2, eds: amp404.eds, heartbeat: 100 ms, heartbeat_timeout: 1 s}
      framing:                          # each sample: the frames after one SYNC (the TPDOs too)
        ACTUATOR_FB: {sync: SYNC}
  channels:                             # node and mapped object (AI Input PV, 0x9130sub1..6)
    L1: {bus: rig, message: AMP1, signal: AI_Input_PV_1}
    L2: {bus: rig, message: AMP1, signal: AI_Input_PV_2}
    L3: {bus: rig, message: AMP1, signal: AI_Input_PV_3}
    L4: {bus: rig, message: AMP1, signal: AI_Input_PV_4}
    L5: {bus: rig, message: AMP1, signal: AI_Input_PV_5}
    L6: {bus: rig, message: AMP1, signal: AI_Input_PV_6}
    L7: {bus: rig, message: AMP2, signal: AI_Input_PV_1}
    L8: {bus: rig, message: AMP2, signal: AI_Input_PV_2}
    L9: {bus: rig, message: AMP2, signal: AI_Input_PV_3}
    L10: {bus: rig, message: AMP2, signal: AI_Input_PV_4}
    L12: {bus: rig, message: AMP2, signal: AI_Input_PV_5}
    L13: {bus: rig, message: AMP2, signal: AI_Input_PV_6}
    displacement: {bus: rig, message: ACTUATOR_FB, signal: displacement}
    actuator_force: {bus: rig, message: ACTUATOR_FB, signal: force}
  setpoint: {bus: rig, message: SETPOINT, rate: 500 Hz}
