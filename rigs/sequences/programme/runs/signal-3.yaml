# One run of the characterisation programme (rigs/sequences/programme/*.yaml, docs/characterise.md).
rigdaq: sequence/1
name: signal-3
description: "tare, signal 3 (band-limited random 0.6 Hz, compression only, rms 19.2 mm)"
steps:
  - tare: {duration: 2 s}
  - signal: {name: "3"}
