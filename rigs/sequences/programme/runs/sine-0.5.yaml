# One run of the characterisation programme (rigs/sequences/programme/*.yaml, docs/characterise.md).
rigdaq: sequence/1
name: sine-0.5
description: "tare, constant-amplitude sine 0.5 Hz, -19 +- 14 mm"
steps:
  - tare: {duration: 2 s}
  - signal: {name: "sine-0.5"}
