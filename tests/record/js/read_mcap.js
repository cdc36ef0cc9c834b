// Independent MCAP check with the TypeScript reader Foxglove is built on (@mcap/core).
// Usage: node read_mcap.js FILE  -> prints one JSON line: stream and indexed reader results.
"use strict";
const fs = require("fs");
const { McapStreamReader, McapIndexedReader } = require("@mcap/core");
const { loadDecompressHandlers } = require("@mcap/support");
// protobufjs, as Foxglove decodes protobuf channels: the type from the schema's descriptor set
const protobuf = require("protobufjs");
const descriptor = require("protobufjs/ext/descriptor");

function fileReadable(buf) {
  return {
    size: async () => BigInt(buf.length),
    read: async (offset, length) =>
      buf.subarray(Number(offset), Number(offset) + Number(length)),
  };
}

async function main() {
  const path = process.argv[2];
  const buf = fs.readFileSync(path);
  const decompressHandlers = await loadDecompressHandlers();
  const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  stream.append(buf);
  const channels = new Map();
  const schemas = new Map();
  const decoders = new Map();
  const perTopic = {};
  const first = {};
  const frames = {};
  let metadata = 0;
  for (let rec; (rec = stream.nextRecord()); ) {
    if (rec.type === "Schema") schemas.set(rec.id, rec);
    if (rec.type === "Channel") {
      channels.set(rec.id, rec.topic);
      if (rec.messageEncoding === "protobuf") {
        const schema = schemas.get(rec.schemaId);
        const set = descriptor.FileDescriptorSet.decode(schema.data);
        decoders.set(rec.id, protobuf.Root.fromDescriptor(set).lookupType(schema.name));
      } else {
        decoders.set(rec.id, null);
      }
    }
    if (rec.type === "Metadata") metadata += 1;
    if (rec.type === "Message") {
      const topic = channels.get(rec.channelId);
      perTopic[topic] = (perTopic[topic] || 0) + 1;
      const type = decoders.get(rec.channelId);
      if (!(topic in first)) {
        first[topic] = { sequence: rec.sequence, logTime: rec.logTime.toString() };
        if (type) {
          const block = type.toObject(type.decode(rec.data), { longs: String, bytes: Array });
          const n = block.dt_ns.length;
          first[topic].block = {
            t0: block.t0_ns,
            frames: n,
            id: block.id[0],
            dlc: block.dlc[0],
            data: block.data.filter((_, k) => k % n === 0).slice(0, block.dlc[0]),
          };
        } else {
          first[topic].json = JSON.parse(new TextDecoder().decode(rec.data));
        }
      }
      if (type) frames[topic] = (frames[topic] || 0) + type.decode(rec.data).dt_ns.length;
    }
  }
  const out = { done: stream.done(), perTopic, first, frames, metadata };
  try {
    const indexed = await McapIndexedReader.Initialize({
      readable: fileReadable(buf),
      decompressHandlers,
    });
    let n = 0;
    for await (const _m of indexed.readMessages()) n += 1;
    out.indexed = { messages: n, chunks: indexed.chunkIndexes.length };
  } catch (err) {
    out.indexed = { error: String(err) };
  }
  process.stdout.write(JSON.stringify(out) + "\n");
}

main().catch((err) => {
  process.stderr.write(String(err && err.stack ? err.stack : err) + "\n");
  process.exit(1);
});
