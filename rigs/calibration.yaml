# rigdaq calibration rig (schema calrig/1; format in docs/calibration.md): one uni-axial cell in
# series with a reference load cell in a force-controlled actuator (Kat 2012, App. A.1).
rigdaq: calrig/1
name: calibration
description: "uni-axial cell in series with a dead-weight-calibrated reference cell, force control"
simulation: sim/calibration.sim.yaml  # truth of the virtual calibration rig
calibration_dir: ../calibration
amplifier: {gauge_factor: 2.1, poisson: 0.3, bridge: full-poisson}
reference: {name: "reference load cell 100 kN (dead-weight calibrated)", full_scale: 100 kN}
limits:
  force: [-45 kN, 25 kN]                # the calibration history spans -39,639 N to +19,819.6 N
procedure:
  zero_return_tolerance: 5 N            # |cell - reference| after unloading
  unloaded_below: 200 N                 # |reference| below this counts as unloaded
  check_cycles: 3                       # load/unload cycles of the first zero-return check
  max_shakedown_cycles: 90              # the thesis needed about 70
  shakedown_batch: 10                   # cycles between zero-return checks
  modulus_range: [150 GPa, 250 GPa]     # plausible for steel (EN19); --force overrides
can:
  sample_rate: 200 Hz                   # ample for 0.5 Hz sines and 4 kN/s ramps; keeps stepped runs fast
  buses:
    cal: {interface: virtual, channel: rigdaq-cal, bitrate: 1 Mbit/s, fd: false, dbc: calibration.dbc}
  channels:
    cell: {bus: cal, message: CAL_AMP, signal: ch_a}
    reference: {bus: cal, message: REF_CELL, signal: force}
    actuator_force: {bus: cal, message: ACTUATOR_FB, signal: force}
    displacement: {bus: cal, message: ACTUATOR_FB, signal: displacement}
  setpoint: {bus: cal, message: FORCE_SETPOINT, rate: 200 Hz}
