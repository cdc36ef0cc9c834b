# One run of the characterisation programme (rigs/sequences/programme/*.yaml, docs/characterise.md).
rigdaq: sequence/1
name: signal-1m
description: "tare, modified signal 1 (0.25 Hz blocks, outer loop -40..-1 mm, never extends)"
steps:
  - tare: {duration: 2 s}
  - signal: {name: "1m"}
