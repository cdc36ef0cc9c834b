# rigdaq signal library (docs/signals.md explains every value).
# Units: displacement m (compression negative), force N, time s, frequency Hz, phase degrees.
# Kat (2012) lost the exact offsets and amplitudes of signals 1 and 2 (THESIS-DIGEST section 3):
# these are rigdaq's, for the multi-leaf spring (about -50 kN near -32 mm; stroke about 0..-60 mm).
# Change a definition => bump `version`; recordings embed the definitions they used.
# tests/signals/test_library_file.py keeps this file equal to rigdaq.signals.DEFAULT_LIBRARY.
version: 1
sample_rate: 200.0            # default rate of exported drive files [Hz]

signals:
  # Signal 1: amplitude study about the outer loop's centre, then two static loads, then the
  # outer loop again. Every block lies inside the outer loop -57..+3 mm, so its loop nests.
  "1":
    kind: blocks
    quantity: displacement
    description: "0.25 Hz blocks nesting in an outer loop -40..+2 mm (in-service)"
    frequency: 0.25
    taper: 4.0                # one period from rest to block 1 and back
    transition: 4.0           # one period between blocks: every block starts at phase 0
    blocks:
      - {offset: -0.019, amplitude: 0.021, cycles: 3}   # -40..2 mm
      - {offset: -0.019, amplitude: 0.014, cycles: 3}   # -33..-5 mm
      - {offset: -0.019, amplitude: 0.007, cycles: 3}   # -26..-12 mm
      - {offset: -0.019, amplitude: 0.0035, cycles: 3}   # -22.5..-15.5 mm
      - {offset: -0.0105, amplitude: 0.007, cycles: 3}   # -17.5..-3.5 mm
      - {offset: -0.028, amplitude: 0.007, cycles: 3}   # -35..-21 mm
      - {offset: -0.019, amplitude: 0.021, cycles: 2}   # -40..2 mm

  # Modified signal 1 (spring-only setup, which cannot be pulled into tension): signal 1 with
  # the outer loop shifted to -57..-1 mm; x <= 0 everywhere, tapers and transitions included.
  "1m":
    kind: blocks
    quantity: displacement
    description: "modified signal 1, never extends: outer loop -40..-1 mm (spring only)"
    frequency: 0.25
    taper: 4.0
    transition: 4.0
    blocks:
      - {offset: -0.0205, amplitude: 0.0195, cycles: 3}   # -40..-1 mm
      - {offset: -0.0205, amplitude: 0.014, cycles: 3}   # -34.5..-6.5 mm
      - {offset: -0.0205, amplitude: 0.007, cycles: 3}   # -27.5..-13.5 mm
      - {offset: -0.0205, amplitude: 0.0035, cycles: 3}   # -24..-17 mm
      - {offset: -0.0105, amplitude: 0.007, cycles: 3}   # -17.5..-3.5 mm
      - {offset: -0.028, amplitude: 0.007, cycles: 3}   # -35..-21 mm
      - {offset: -0.0205, amplitude: 0.0195, cycles: 2}   # -40..-1 mm

  # Signal 2: static-load study, four offsets at one small amplitude, plus a mid amplitude,
  # all inside the outer loop -57..-3 mm.
  "1m-short":
    kind: blocks
    quantity: displacement
    description: "modified signal 1 shortened for demos: outer, inner and offset loop"
    frequency: 0.25
    taper: 4.0
    transition: 4.0
    blocks:
      - {offset: -0.0205, amplitude: 0.0195, cycles: 2}   # -40..-1 mm
      - {offset: -0.0205, amplitude: 0.007, cycles: 2}   # -27.5..-13.5 mm
      - {offset: -0.028, amplitude: 0.007, cycles: 1}   # -35..-21 mm

  "2":
    kind: blocks
    quantity: displacement
    description: "0.25 Hz static-load steps, 5.5 mm amplitude, outer loop -40..-3 mm"
    frequency: 0.25
    taper: 4.0
    transition: 4.0
    blocks:
      - {offset: -0.0215, amplitude: 0.0185, cycles: 3}   # -40..-3 mm
      - {offset: -0.009, amplitude: 0.0055, cycles: 3}   # -14.5..-3.5 mm
      - {offset: -0.016, amplitude: 0.0055, cycles: 3}   # -21.5..-10.5 mm
      - {offset: -0.023, amplitude: 0.0055, cycles: 3}   # -28.5..-17.5 mm
      - {offset: -0.03, amplitude: 0.0055, cycles: 3}   # -35.5..-24.5 mm
      - {offset: -0.0215, amplitude: 0.0105, cycles: 3}   # -32..-11 mm
      - {offset: -0.0215, amplitude: 0.0185, cycles: 2}   # -40..-3 mm

  # Signals 3-5: band-limited random, flat spectrum up to 0.6 Hz, nothing above. rms is taken
  # about zero (the unloaded spring), over the whole signal, tapers included.
  "3":
    kind: random
    quantity: displacement
    description: "band-limited random 0.6 Hz, compression only, rms 19.2 mm"
    bandwidth: 0.6
    rms: 0.0192
    sign: compression         # x <= 0
    duration: 600.0           # whole signal, tapers included
    taper: 10.0
    seed: 0

  "3-short":
    kind: random
    quantity: displacement
    description: "signal 3 shortened to 60 s for demos (same bandwidth, rms and sign)"
    bandwidth: 0.6
    rms: 0.0192
    sign: compression
    duration: 60.0
    taper: 5.0
    seed: 0

  "4":
    kind: random
    quantity: displacement
    description: "band-limited random 0.6 Hz, compression and extension, rms 16.9 mm"
    bandwidth: 0.6
    rms: 0.0169
    sign: both
    offset_std: -1.0          # mean one standard deviation into compression
    duration: 600.0
    taper: 10.0
    seed: 0

  "5":
    kind: random
    quantity: displacement
    description: "band-limited random 0.6 Hz, extension only, rms 23 mm"
    bandwidth: 0.6
    rms: 0.023
    sign: extension           # x >= 0
    duration: 600.0
    taper: 10.0
    seed: 0

  # Frequency independence (digest section 0): the same -19 +- 14 mm loop as signal 1's second
  # block, at 0.05 and 0.5 Hz, and a constant-amplitude sweep.
  "sine-0.05":
    kind: sine
    quantity: displacement
    description: "constant-amplitude sine 0.05 Hz, -19 +- 14 mm"
    frequency: 0.05
    offset: -0.019
    amplitude: 0.014
    cycles: 3
    taper: 20.0

  "sine-0.5":
    kind: sine
    quantity: displacement
    description: "constant-amplitude sine 0.5 Hz, -19 +- 14 mm"
    frequency: 0.5
    offset: -0.019
    amplitude: 0.014
    cycles: 10
    taper: 4.0

  "sweep":
    kind: sweep
    quantity: displacement
    description: "logarithmic sine sweep 0.05 -> 4 Hz, -19 +- 5 mm"
    f0: 0.05
    f1: 4.0
    duration: 300.0           # the sweep itself, between the tapers
    method: logarithmic
    offset: -0.019
    amplitude: 0.005          # 3.2 m/s^2 and 0.13 m/s at 4 Hz
    taper: 20.0

  # Calibration of uni-axial cells (Kat (2012) Appendix A.1, digest section 1).
  "shakedown":
    kind: sine
    quantity: force
    description: "cell shakedown: 22,300 N about -22,300 N at 0.5 Hz, 70 cycles"
    frequency: 0.5
    offset: -22300.0          # the mean
    amplitude: 22300.0
    cycles: 70
    phase: 90.0               # F = -22300 + 22300 cos: starts and ends at 0 N, at rest
    taper: 0.0

  "calibration":
    kind: history
    quantity: force
    description: "cell calibration: -39,639 N to +19,819.6 N, reversals and dwells"
    rate: 4000.0              # mean ramp rate [N/s]; peak pi/2 times that
    levels:                   # [force N, dwell s], from 0 N; quarter steps of -39,639 N and
      - [0.0, 5.0]            # half steps of +19,819.6 N, each visited loading and unloading
      - [-9909.75, 5.0]
      - [-19819.5, 5.0]
      - [-29729.25, 5.0]
      - [-39639.0, 10.0]      # reversal
      - [-29729.25, 5.0]
      - [-19819.5, 5.0]
      - [-9909.75, 5.0]
      - [0.0, 10.0]
      - [9909.8, 5.0]
      - [19819.6, 10.0]       # reversal
      - [9909.8, 5.0]
      - [0.0, 10.0]
      - [-19819.5, 5.0]
      - [-39639.0, 5.0]       # reversal
      - [-9909.75, 5.0]       # reversal
      - [-29729.25, 5.0]      # reversal
      - [0.0, 10.0]
