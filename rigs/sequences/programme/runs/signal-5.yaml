# One run of the characterisation programme (rigs/sequences/programme/*.yaml, docs/characterise.md).
# Signal 5 peaks at +41.4 mm, beyond the in-service rig's +40 mm stroke limit: scaled by 0.95
# (peak +39.3 mm, rms 21.9 mm instead of 23 mm).
rigdaq: sequence/1
name: signal-5
description: "tare, signal 5 scaled 0.95 (band-limited random, extension only; in-service only)"
steps:
  - tare: {duration: 2 s}
  - signal: {name: "5", scale: 0.95}
