// Decodes every message of a polypack recording the way Foxglove does: @mcap/core for the MCAP
// container (with Foxglove's WebAssembly zstd and lz4 decompressors) and protobufjs for the
// messages, built from the FileDescriptorSet each channel's schema carries. No generated code.
//
//   node read.mjs REC.mcap          finished file: the indexed reader (summary, chunk indexes)
//   node read.mjs REC.mcap stream   any file, front to back, stopping at a cut
//
// Prints one JSON object: messages per topic, the sum of all /particles x, and why a stream
// stopped. tests/record_typescript_reader.rs compares it with polypack's own reader.
import { readFile } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import zstd from "@foxglove/wasm-zstd";
import lz4 from "@foxglove/wasm-lz4";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";

const [path, mode = "indexed"] = process.argv.slice(2);
await zstd.isLoaded;
const decompressHandlers = {
  zstd: (data, size) => zstd.decompress(data, Number(size)),
  lz4: (data, size) => lz4(data, Number(size)),
};

const types = new Map(); // schema id -> protobufjs Type
const channels = new Map(); // channel id -> { topic, schemaId }
const counts = {};
let xSum = 0;
let stopped = null;

function schema(record) {
  if (record.encoding !== "protobuf") throw new Error(`schema encoding ${record.encoding}`);
  const set = descriptor.FileDescriptorSet.decode(record.data);
  const root = protobuf.Root.fromDescriptor(set);
  types.set(record.id, root.lookupType(record.name));
}

function message(record) {
  const channel = channels.get(record.channelId);
  const decoded = types.get(channel.schemaId).decode(record.data);
  const object = decoded.constructor.toObject(decoded, { longs: Number, enums: String });
  counts[channel.topic] = (counts[channel.topic] ?? 0) + 1;
  if (channel.topic === "/particles") for (const x of object.x ?? []) xSum += x;
}

const bytes = await readFile(path);
if (mode === "indexed") {
  const reader = await McapIndexedReader.Initialize({
    readable: {
      size: async () => BigInt(bytes.byteLength),
      read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
    },
    decompressHandlers,
  });
  for (const s of reader.schemasById.values()) schema(s);
  for (const c of reader.channelsById.values()) channels.set(c.id, { topic: c.topic, schemaId: c.schemaId });
  for await (const m of reader.readMessages()) message(m);
} else {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(bytes);
  try {
    for (let r; (r = reader.nextRecord()); ) {
      if (r.type === "Schema") schema(r);
      else if (r.type === "Channel") channels.set(r.id, { topic: r.topic, schemaId: r.schemaId });
      else if (r.type === "Message") message(r);
    }
    if (!reader.done()) stopped = "the file ends inside a record";
  } catch (error) {
    stopped = String(error);
  }
}
console.log(JSON.stringify({ counts, x_sum: xSum, stopped }));
