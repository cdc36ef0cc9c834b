"""Child script: read an MCAP with the python ``mcap`` package only; print counts and frames.

Run in a separate process by the tests (an independent reader: no rigdaq import).
"""

import json
import sys

from mcap.reader import make_reader


def main(path: str) -> None:
    counts: dict[str, int] = {}
    frames: dict[str, list[list[object]]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic.startswith("/can/"):
                if schema.encoding != "jsonschema" or channel.message_encoding != "json":
                    raise SystemExit(f"bad encodings on {channel.topic}")
                o = json.loads(message.data)
                t = o["timestamp"]["sec"] * 10**9 + o["timestamp"]["nsec"]
                frames.setdefault(channel.topic, []).append(
                    [t, message.log_time, message.sequence, o["id"], o["dlc"], o["data"], o["fd"]]
                )
        meta = sorted(m.name for m in reader.iter_metadata())
    out = {
        "counts": counts,
        "frames": frames,
        "metadata": meta,
        "chunks": len(summary.chunk_indexes),
        "statistics": summary.statistics.message_count,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
