# A short characterisation for the demo: tare, modified signal 1, signal 3 (shortened).
rigdaq: sequence/1
name: demo
description: "tare, modified signal 1 and signal 3 at reduced length (demo, under two minutes)"
steps:
  - tare: {duration: 2 s}
  - signal: {name: 1m-short}
  - dwell: {duration: 1 s}
  - signal: {name: 3-short}
