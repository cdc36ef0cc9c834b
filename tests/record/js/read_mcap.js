// Independent MCAP check with the TypeScript reader Foxglove is built on (@mcap/core).
// Usage: node read_mcap.js FILE  -> prints one JSON line: stream and indexed reader results.
"use strict";
const fs = require("fs");
const { McapStreamReader, McapIndexedReader } = require("@mcap/core");
const { loadDecompressHandlers } = require("@mcap/support");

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
  const perTopic = {};
  const first = {};
  let metadata = 0;
  for (let rec; (rec = stream.nextRecord()); ) {
    if (rec.type === "Channel") channels.set(rec.id, rec.topic);
    if (rec.type === "Metadata") metadata += 1;
    if (rec.type === "Message") {
      const topic = channels.get(rec.channelId);
      perTopic[topic] = (perTopic[topic] || 0) + 1;
      if (!(topic in first)) {
        first[topic] = {
          sequence: rec.sequence,
          logTime: rec.logTime.toString(),
          json: JSON.parse(new TextDecoder().decode(rec.data)),
        };
      }
    }
  }
  const out = { done: stream.done(), perTopic, first, metadata };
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
