# One run of the characterisation programme (rigs/sequences/programme/*.yaml, docs/characterise.md).
rigdaq: sequence/1
name: sweep
description: "tare, logarithmic sine sweep 0.05 -> 4 Hz, -19 +- 5 mm"
steps:
  - tare: {duration: 2 s}
  - signal: {name: "sweep"}
