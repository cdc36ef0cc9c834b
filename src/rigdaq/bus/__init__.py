"""CAN bus layer: bus opening, acquisition, alignment, conversion, setpoint stream, link health.

Built on the CAN model of :mod:`rigdaq.canmodel` (frames, DBC layouts, codec, PDO mappings)
and a rig's :mod:`rigdaq.config`. Modules (docs/bus.md): ``open`` (python-can buses of a rig,
SocketCAN socket tuning), ``health`` (link-health record), ``align`` (samples by counter),
``samples`` (frames -> aligned samples), ``acquire`` (receive threads, bounded rings, bus-off
recovery), ``pipeline`` (ratio -> strain -> force -> Eq A.5 loads, tare), ``setpoint``
(actuator setpoint stream), ``busload`` (worst-case bus load, 80 % limit).
"""
