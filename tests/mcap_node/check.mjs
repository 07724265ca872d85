// Reads an MCAP file with independent tools and prints what it found as JSON:
//   @mcap/core's indexed reader (summary, chunk and message indexes; chunk CRCs) and its
//   stream reader (every record in file order, with CRCs), and
//   @foxglove/rosmsg2-serialization decoding every message's CDR with the file's own
//   ros2msg schema text.
// Usage: node check.mjs FILE.mcap  ->  {"messages": N, "topics": {topic: {count, schema, first}}}
// Exits non-zero with the error on stderr when anything fails.
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import zstd from "@foxglove/wasm-zstd";
import lz4 from "@foxglove/wasm-lz4";
import { open, readFile } from "node:fs/promises";

const path = process.argv[2];
await zstd.isLoaded;
await lz4.isLoaded;
const decompressHandlers = {
  zstd: (data, size) => zstd.decompress(data, Number(size)),
  lz4: (data, size) => lz4(data, Number(size)),
};

// Plain JSON of a decoded message: typed arrays of up to 64 values as lists, longer ones as
// their length.
function plain(v) {
  if (ArrayBuffer.isView(v)) return v.length <= 64 ? Array.from(v) : { length: v.length };
  if (Array.isArray(v)) return v.map(plain);
  if (typeof v === "bigint") return Number(v);
  if (v && typeof v === "object") return Object.fromEntries(Object.entries(v).map(([k, x]) => [k, plain(x)]));
  return v;
}

const fh = await open(path, "r");
const size = BigInt((await fh.stat()).size);
const readable = {
  size: async () => size,
  read: async (offset, length) => {
    const b = new Uint8Array(Number(length));
    await fh.read(b, 0, Number(length), Number(offset));
    return b;
  },
};
const indexed = await McapIndexedReader.Initialize({ readable, decompressHandlers });
const decoders = new Map();
const topics = {};
let messages = 0;
for await (const msg of indexed.readMessages({ validateCrcs: true })) {
  const ch = indexed.channelsById.get(msg.channelId);
  const schema = indexed.schemasById.get(ch.schemaId);
  if (ch.messageEncoding !== "cdr" || schema.encoding !== "ros2msg") throw new Error(`${ch.topic}: ${ch.messageEncoding}/${schema.encoding}`);
  let d = decoders.get(ch.id);
  if (!d) {
    d = new MessageReader(parse(new TextDecoder().decode(schema.data), { ros2: true }));
    decoders.set(ch.id, d);
  }
  const m = d.readMessage(msg.data);
  const t = (topics[ch.topic] ??= { count: 0, schema: schema.name });
  if (t.count === 0) t.first = plain(m);
  t.count++;
  messages++;
}
await fh.close();

// The whole file once more, record by record.
const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
stream.append(await readFile(path));
let streamed = 0, footer = false;
for (let r; (r = stream.nextRecord()); ) {
  if (r.type === "Message") streamed++;
  if (r.type === "Footer") footer = true;
}
if (!stream.done() || !footer) throw new Error("the stream reader did not reach the footer");
if (streamed !== messages) throw new Error(`stream reader: ${streamed} messages, indexed reader: ${messages}`);
console.log(JSON.stringify({ messages, topics }));
