"""Child script: read an MCAP with the python ``mcap`` package only; print counts and frames.

Run in a separate process by the tests (an independent reader: no rigdaq import). The frame
blocks are decoded with the ``protobuf`` package from the schema embedded in the file.
"""

import json
import sys
from collections.abc import Callable
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

_CLASSES: dict[int, Any] = {}


def message_class(schema: Any) -> Callable[[bytes], Any]:
    """The protobuf message class of a schema (its FileDescriptorSet), via the protobuf package."""
    if schema.id not in _CLASSES:
        fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
        pool = descriptor_pool.DescriptorPool()
        for file in fds.file:
            pool.Add(file)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
        _CLASSES[schema.id] = cls.FromString
    return _CLASSES[schema.id]


def main(path: str) -> None:
    counts: dict[str, int] = {}
    frames: dict[str, list[list[object]]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic.startswith("/can/"):
                if schema.encoding != "protobuf" or channel.message_encoding != "protobuf":
                    raise SystemExit(f"bad encodings on {channel.topic}")
                block = message_class(schema)(message.data)
                n = len(block.dt_ns)
                counts[channel.topic] += n - 1  # frames, not messages
                for i in range(n):
                    data = block.data[i::n][: block.dlc[i]]
                    frames.setdefault(channel.topic, []).append(
                        [
                            block.t0_ns + block.dt_ns[i],
                            message.log_time,
                            message.sequence + i,
                            block.id[i],
                            block.dlc[i],
                            list(data),
                            bool(block.flags[i] & 0x08),
                        ]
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
