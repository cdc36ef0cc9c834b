"""CAN bus layer: bus opening, DBC block codec, acquisition, setpoint stream, link health."""
