"""CAN bus layer: bus opening, DBC block codec, acquisition, setpoint stream, link health.

Modules (docs/bus.md): ``open`` (python-can buses of a rig, SocketCAN socket tuning), ``dbc``
(DBC files -> fixed bit layouts, message keys, multiplexed signal sets), ``codec``
(vectorised block decoder/encoder), ``health`` (link-health record), ``align`` (samples by
counter), ``samples`` (frames -> aligned samples), ``acquire`` (receive threads, bounded rings,
bus-off recovery), ``pipeline`` (ratio -> strain -> force -> Eq A.5 loads, tare), ``setpoint``
(actuator setpoint stream), ``busload`` (worst-case bus load, 80 % limit).
"""
