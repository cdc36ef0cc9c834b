"""The CAN model: frame records, DBC layouts, the block codec, CANopen PDO mappings and scaling.

The layer under :mod:`rigdaq.config` (which builds a rig's CAN section on it) and
:mod:`rigdaq.bus` (which moves its frames): it imports nothing of rigdaq but
:mod:`rigdaq.errors` and :mod:`rigdaq.fileio`. Modules (docs/bus.md): ``frames`` (the one frame
record, :class:`~rigdaq.canmodel.frames.Frames`), ``dbc`` (DBC files -> fixed bit layouts,
message keys, multiplexed signal sets, compiled once per message set), ``codec`` (vectorised
block decoder), ``encoder`` (its inverse), ``eds`` (EDS/DCF files as checked canopen object
dictionaries), ``pdo`` (CANopen TPDO mappings as DBC messages), ``scaling`` (CiA 404
process-value scaling).
"""
