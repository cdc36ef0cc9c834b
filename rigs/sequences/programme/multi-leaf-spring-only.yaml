# rigdaq characterisation programme (schema programme/1; docs/characterise.md): Kat (2012) Ch 2-3
# for the multi-leaf spring in the spring-only setup. Each run is one sequence file (a tare and
# one signal) recorded as its own run; runs at another hanger position (Table 2.1) wait for the
# operator to move the hangers and rerun with a rig file at that position (runs already recorded
# are never repeated). The spring-only setup cannot be pulled into tension: no signals 1, 4, 5.
rigdaq: programme/1
name: multi-leaf-spring-only
spring: multi-leaf
setup: spring-only
description: "signals 1m, 2, 3, the sines and the sweep at Normal; 1m and 3 at Min, Pos3, Pos5"
training: [1m, "3"]        # the EPLS and the networks are fitted to these, validated on the rest
runs:
  - {name: 1m, sequence: runs/signal-1m.yaml, position: Normal}
  - {name: "2", sequence: runs/signal-2.yaml, position: Normal}
  - {name: "3", sequence: runs/signal-3.yaml, position: Normal}
  - {name: sine-0.05, sequence: runs/sine-0.05.yaml, position: Normal}
  - {name: sine-0.5, sequence: runs/sine-0.5.yaml, position: Normal}
  - {name: sweep, sequence: runs/sweep.yaml, position: Normal}
  - {name: 1m, sequence: runs/signal-1m.yaml, position: Min}
  - {name: "3", sequence: runs/signal-3.yaml, position: Min}
  - {name: 1m, sequence: runs/signal-1m.yaml, position: Pos3}
  - {name: "3", sequence: runs/signal-3.yaml, position: Pos3}
  - {name: 1m, sequence: runs/signal-1m.yaml, position: Pos5}
  - {name: "3", sequence: runs/signal-3.yaml, position: Pos5}
