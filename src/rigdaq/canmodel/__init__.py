"""The CAN model: frame records, DBC layouts, the block codec, CANopen PDO mappings and scaling.

The layer under :mod:`rigdaq.config` (which builds a rig's CAN section on it) and
:mod:`rigdaq.bus` (which moves its frames): it imports nothing of rigdaq but
:mod:`rigdaq.errors` and :mod:`rigdaq.fileio`. Modules (docs/bus.md): ``frames`` (the one frame
record, :class:`~rigdaq.canmodel.frames.Frames`), ``dbc`` (DBC files -> fixed bit layouts,
message keys, multiplexed signal sets), ``codec`` (vectorised block decoder/encoder), ``pdo``
(CANopen PDO mappings from EDS/DCF files), ``scaling`` (CiA 404 process-value scaling).
"""
