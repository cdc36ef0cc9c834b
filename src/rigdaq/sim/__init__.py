"""The virtual rig: simulated actuator, leaf spring, hangers, 6clcs and amplifiers on a CAN bus.

Start with :class:`rigdaq.sim.rig.VirtualRig` (``docs/virtual-rig.md``); the truth it simulates
is read by :func:`rigdaq.config.truth.load_truth` from ``rigs/sim/*.sim.yaml``.
"""
