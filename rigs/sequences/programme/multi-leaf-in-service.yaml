# rigdaq characterisation programme (schema programme/1; docs/characterise.md): Kat (2012) Ch 2-3
# for the multi-leaf spring in the in-service setup (wear-plate hangers, radius rod), where the
# spring can be extended: signals 1-5, the sines and the sweep at Normal.
rigdaq: programme/1
name: multi-leaf-in-service
spring: multi-leaf
setup: in-service
description: "signals 1, 2, 3, 4, 5, the sines and the sweep at Normal"
training: ["1", "3"]
runs:
  - {name: "1", sequence: runs/signal-1.yaml, position: Normal}
  - {name: "2", sequence: runs/signal-2.yaml, position: Normal}
  - {name: "3", sequence: runs/signal-3.yaml, position: Normal}
  - {name: "4", sequence: runs/signal-4.yaml, position: Normal}
  - {name: "5", sequence: runs/signal-5.yaml, position: Normal}
  - {name: sine-0.05, sequence: runs/sine-0.05.yaml, position: Normal}
  - {name: sine-0.5, sequence: runs/sine-0.5.yaml, position: Normal}
  - {name: sweep, sequence: runs/sweep.yaml, position: Normal}
