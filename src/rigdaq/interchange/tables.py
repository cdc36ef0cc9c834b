"""CSV and Parquet export of a run's processed channels (pyarrow), for spreadsheets and dataframes.

One row per sample, one column per processed channel (:mod:`rigdaq.interchange.channels`).
Parquet keeps each column's unit and description as field metadata (``unit``,
``description``) and the run's start as schema metadata (``rigdaq.start_ns``); CSV puts the
unit in the header (``displacement [m]``) and writes every float so that it reads back to the
same double.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from rigdaq.interchange.channels import RunColumns, open_columns
from rigdaq.interchange.output import new_file

__all__ = ["FORMATS", "export_table"]

FORMATS = ("csv", "parquet")


def _schema(cols: RunColumns, csv: bool) -> pa.Schema:
    fields = []
    for c in cols.columns:
        name = f"{c.name} [{c.unit}]" if csv and c.unit else c.name
        meta = {"unit": c.unit, "description": c.description}
        fields.append(pa.field(name, pa.from_numpy_dtype(c.dtype), metadata=meta))
    return pa.schema(fields, metadata={"rigdaq.start_ns": str(cols.start_ns)})


def export_table(h5: Path, target: Path, fmt: str) -> tuple[Path, int, int]:
    """Write the processed channels of ``h5`` to ``target`` as ``csv`` or ``parquet``;
    returns it, the rows and the columns written.

    Raises
    ------
    RecordingError
        ``target`` exists, or ``h5`` is not a run file.
    """
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r}: expected one of {FORMATS}")
    f, cols = open_columns(h5)
    try:
        schema = _schema(cols, fmt == "csv")
        with new_file(target) as partial:
            writer: pq.ParquetWriter | pacsv.CSVWriter
            if fmt == "parquet":
                writer = pq.ParquetWriter(partial, schema, compression="zstd")
            else:
                writer = pacsv.CSVWriter(partial, schema)
            with writer:
                for block in cols.blocks():
                    arrays = [pa.array(block[c.name]) for c in cols.columns]
                    writer.write_table(pa.Table.from_arrays(arrays, schema=schema))
        return target, cols.rows, len(cols.columns)
    finally:
        f.close()
