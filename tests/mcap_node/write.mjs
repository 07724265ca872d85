// Writes MCAP files with @mcap/core's writer and CDR from @foxglove/rosmsg2-serialization,
// for semfuse's reader to read: three layouts (zstd chunks with every index; zstd chunks
// without message or chunk indexes; no chunks at all; wasm-lz4 only decompresses). Usage: node write.mjs OUTDIR
import { McapWriter } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageWriter } from "@foxglove/rosmsg2-serialization";
import zstd from "@foxglove/wasm-zstd";
import { open } from "node:fs/promises";

const SEP = "=".repeat(80) + "\n";
const HEADER = SEP + "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n" +
  SEP + "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const POSE_STAMPED = "std_msgs/Header header\ngeometry_msgs/Pose pose\n" + HEADER +
  SEP + "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n" +
  SEP + "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n" +
  SEP + "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";
const POINT_CLOUD2 = "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\nbool is_bigendian\n" +
  "uint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n" + HEADER +
  SEP + "MSG: sensor_msgs/PointField\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n";

await zstd.isLoaded;
const outdir = process.argv[2];
const layouts = {
  "js_zstd.mcap": { compressChunk: (d) => ({ compression: "zstd", compressedData: zstd.compress(d) }), chunkSize: 64 },
  "js_zstd_noindex.mcap": { compressChunk: (d) => ({ compression: "zstd", compressedData: zstd.compress(d) }), chunkSize: 64, useMessageIndex: false, useChunkIndex: false },
  "js_nochunks.mcap": { useChunks: false },
};
for (const [name, options] of Object.entries(layouts)) {
  const fh = await open(`${outdir}/${name}`, "w");
  let pos = 0n;
  const writable = { position: () => pos, write: async (b) => { await fh.write(b); pos += BigInt(b.byteLength); } };
  const w = new McapWriter({ writable, ...options });
  await w.start({ profile: "ros2", library: "mcap-js" });
  const poseSchema = await w.registerSchema({ name: "geometry_msgs/msg/PoseStamped", encoding: "ros2msg", data: new TextEncoder().encode(POSE_STAMPED) });
  const cloudSchema = await w.registerSchema({ name: "sensor_msgs/msg/PointCloud2", encoding: "ros2msg", data: new TextEncoder().encode(POINT_CLOUD2) });
  const poses = await w.registerChannel({ topic: "/pose", schemaId: poseSchema, messageEncoding: "cdr", metadata: new Map() });
  const clouds = await w.registerChannel({ topic: "/points", schemaId: cloudSchema, messageEncoding: "cdr", metadata: new Map() });
  const poseWriter = new MessageWriter(parse(POSE_STAMPED, { ros2: true }));
  const cloudWriter = new MessageWriter(parse(POINT_CLOUD2, { ros2: true }));
  for (let i = 0; i < 5; i++) {
    const t = BigInt(10 + i) * 1000000000n;
    const pose = { header: { stamp: { sec: 10 + i, nanosec: 0 }, frame_id: "map" },
                   pose: { position: { x: i, y: 2 * i, z: 0.5 }, orientation: { x: 0, y: 0, z: 0, w: 1 } } };
    await w.addMessage({ channelId: poses, sequence: i, logTime: t, publishTime: t, data: poseWriter.writeMessage(pose) });
  }
  const data = new Uint8Array(3 * 12);
  const f = new Float32Array(data.buffer);
  f.set([1, 2, 3, 4, 5, 6, 7, 8, 9]);
  const cloud = { header: { stamp: { sec: 12, nanosec: 500000000 }, frame_id: "os" }, height: 1, width: 3,
                  fields: ["x", "y", "z"].map((n, k) => ({ name: n, offset: 4 * k, datatype: 7, count: 1 })),
                  is_bigendian: false, point_step: 12, row_step: 36, data, is_dense: true };
  await w.addMessage({ channelId: clouds, sequence: 0, logTime: 12500000000n, publishTime: 12500000000n, data: cloudWriter.writeMessage(cloud) });
  await w.end();
  await fh.close();
}
