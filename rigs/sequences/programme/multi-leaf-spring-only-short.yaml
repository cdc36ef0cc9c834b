# The multi-leaf spring-only programme SHORTENED for the virtual rig and the tests (schema
# programme/1; docs/characterise.md): the demo's short signals (1m-short, 3-short), a second
# realisation of 3-short and the 0.5 Hz sine, at the rig file's hanger position only. About
# 200 s of rig time (about 45 s on the stepped virtual rig of a 2-core machine).
rigdaq: programme/1
name: multi-leaf-spring-only-short
spring: multi-leaf
setup: spring-only
description: "shortened: 1m-short, 3-short, 3-short (seed 1) and sine-0.5 at one position"
shortened: true
training: [1m-short, 3-short]
runs:
  - {name: 1m-short, sequence: runs/signal-1m-short.yaml}
  - {name: 3-short, sequence: runs/signal-3-short.yaml}
  - {name: 3-short-b, sequence: runs/signal-3-short-b.yaml}
  - {name: sine-0.5, sequence: runs/sine-0.5.yaml}
