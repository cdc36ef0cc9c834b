"""Run in a separate process by the export tests: read an export with asammdf or pyarrow and
print what it holds as JSON (so the test compares values written and read by different code)."""

from __future__ import annotations

import json
import sys

import numpy as np


def mdf(path: str, dbc: str) -> dict[str, object]:
    from asammdf import MDF

    m = MDF(path)
    groups = {g.channel_group.acq_name: g.channel_group.cycles_nr for g in m.groups}
    frames = {}
    for i, g in enumerate(m.groups):
        name = g.channel_group.comment  # asammdf names every bus logging group "CAN"
        if name.startswith("CAN_DataFrame "):
            s = m.get("CAN_DataFrame", group=i)
            frames[name] = {
                "t": s.timestamps.tolist(),
                "id": s.samples["CAN_DataFrame.ID"].tolist(),
                "bus": s.samples["CAN_DataFrame.BusChannel"].tolist(),
                "dir": s.samples["CAN_DataFrame.Dir"].tolist(),
                "data": np.asarray(s.samples["CAN_DataFrame.DataBytes"]).tolist(),
            }
    index = [g.channel_group.acq_name for g in m.groups].index("processed")
    processed = {}
    for name in (c.name for c in m.groups[index].channels):
        if name == "time":
            continue
        s = m.get(name, group=index)
        processed[name] = {"unit": s.unit, "values": s.samples.tolist()}
    decoded = m.extract_bus_logging(database_files={"CAN": [(dbc, 0)]})
    disp = decoded.get("ACTUATOR_FB.displacement")
    return {
        "start_ns": int(m.header.abs_time),
        "groups": groups,
        "frames": frames,
        "attachments": [a.file_name for a in m.attachments],
        "processed": processed,
        "displacement": {"unit": disp.unit, "values": disp.samples.tolist()},
    }


def parquet(path: str) -> dict[str, object]:
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    return {
        "columns": {
            f.name: {
                "unit": (f.metadata or {}).get(b"unit", b"").decode(),
                "values": table.column(f.name).to_pylist(),
            }
            for f in table.schema
        },
        "start_ns": table.schema.metadata[b"rigdaq.start_ns"].decode(),
    }


def csv(path: str) -> dict[str, object]:
    import pyarrow.csv as pacsv

    table = pacsv.read_csv(path)
    return {"columns": {n: {"values": table.column(n).to_pylist()} for n in table.column_names}}


if __name__ == "__main__":
    kind, *rest = sys.argv[1:]
    json.dump({"mdf": mdf, "parquet": parquet, "csv": csv}[kind](*rest), sys.stdout)
