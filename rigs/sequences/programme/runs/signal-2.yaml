# One run of the characterisation programme (rigs/sequences/programme/*.yaml, docs/characterise.md).
rigdaq: sequence/1
name: signal-2
description: "tare, signal 2 (0.25 Hz static-load steps, 5.5 mm amplitude)"
steps:
  - tare: {duration: 2 s}
  - signal: {name: "2"}
