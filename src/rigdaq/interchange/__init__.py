"""Interchange with the tools labs already use: MDF4, CSV and Parquet out; BLF, ASC, candump and
MF4 bus logs in (see ``docs/interchange.md``)."""
