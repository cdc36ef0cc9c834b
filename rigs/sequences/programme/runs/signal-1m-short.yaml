# One run of the characterisation programme (rigs/sequences/programme/*.yaml, docs/characterise.md).
rigdaq: sequence/1
name: signal-1m-short
description: "tare, modified signal 1 shortened (outer, inner and offset loop)"
steps:
  - tare: {duration: 2 s}
  - signal: {name: "1m-short"}
