# One run of the characterisation programme (rigs/sequences/programme/*.yaml, docs/characterise.md).
rigdaq: sequence/1
name: signal-3-short
description: "tare, signal 3 shortened to 60 s"
steps:
  - tare: {duration: 2 s}
  - signal: {name: "3-short"}
