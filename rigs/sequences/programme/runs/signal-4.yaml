# One run of the characterisation programme (rigs/sequences/programme/*.yaml, docs/characterise.md).
rigdaq: sequence/1
name: signal-4
description: "tare, signal 4 (band-limited random, compression and extension; in-service only)"
steps:
  - tare: {duration: 2 s}
  - signal: {name: "4"}
