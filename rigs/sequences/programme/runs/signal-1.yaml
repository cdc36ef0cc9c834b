# One run of the characterisation programme (rigs/sequences/programme/*.yaml, docs/characterise.md).
rigdaq: sequence/1
name: signal-1
description: "tare, signal 1 (0.25 Hz blocks, outer loop -40..+2 mm; in-service only)"
steps:
  - tare: {duration: 2 s}
  - signal: {name: "1"}
