# Truth of the virtual calibration rig (schema calsim/1; docs/calibration.md). What the cells
# really are: rigdaq's calibration records (calibration/) must discover these, never read them.
rigdaq: calsim/1
seed: 7
bridge: {type: full-poisson, gauge_factor: 2.1, poisson: 0.3, noise: 1.0e-7}   # noise rms [V/V]
reference: {noise: 1.0}                     # rms [N] of the reference cell
actuator: {time_constant: 0.01, rate_limit: 500000.0}   # force control: [s], [N/s]
residual_offset:                            # residual surface stresses (Kat 2012, App. A.1)
  initial: 120.0                            # [N] offset after the first unloading
  decay_cycles: 14.0                        # e-folding in load cycles (gone after ~70 cycles)
  cycle_threshold: 5000.0                   # [N] |load| that counts as a load cycle
cells:                                      # true E [Pa] = Table A.3, true A [m^2] = Table A.1
  L1:  {youngs_modulus: 207.09e9, area: 1.0e-4}
  L2:  {youngs_modulus: 192.0e9,  area: 0.00010754}
  L3:  {youngs_modulus: 200.41e9, area: 0.00010421}
  L4:  {youngs_modulus: 211.54e9, area: 0.00009604}
  L5:  {youngs_modulus: 211.34e9, area: 0.00009614}
  L6:  {youngs_modulus: 208.4e9,  area: 0.00009751}
  L7:  {youngs_modulus: 210.0e9,  area: 0.00009851}
  L8:  {youngs_modulus: 211.5e9,  area: 0.00009496}
  L9:  {youngs_modulus: 211.0e9,  area: 0.00009712}
  L10: {youngs_modulus: 210.4e9,  area: 0.00009752}
  L11: {youngs_modulus: 209.0e9,  area: 0.00009900}   # never calibrated in the thesis: a plausible steel value
  L12: {youngs_modulus: 211.0e9,  area: 0.00009545}
  L13: {youngs_modulus: 211.35e9, area: 0.00009487}
