// A bag's .mcap read with Foxglove's own parsers, as Foxglove opens a file: @mcap/core's indexed
// reader (summary, chunk indexes, decompression by @mcap/support), every channel's ros2msg schema
// parsed by @foxglove/rosmsg and each message decoded by @foxglove/rosmsg2-serialization.
// Prints one JSON object (tests/test_foxglove.py):
//   channels: topic -> {schemaName, schemaEncoding, messageEncoding, count, decoded, error}
//   scene: per /biobiped/scene message {logTime, frameId, cubes, lines, arrows, trunkZ, colors}
//   sceneSchemaMatches: the scene channel's schema parses to the same definitions as Foxglove's
//   own ROS 2 SceneUpdate schema (@foxglove/schemas)
// `node check_bag.mjs --schema` prints that schema of Foxglove's instead.
import { open } from "node:fs/promises";

import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import internal from "@foxglove/schemas/internal.js";
import { McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";

const { foxgloveMessageSchemas, generateRosMsgMergedSchema } = internal;
const foxgloveScene = generateRosMsgMergedSchema(foxgloveMessageSchemas.SceneUpdate, { rosVersion: 2 });

if (process.argv[2] === "--schema") {
  process.stdout.write(foxgloveScene);
  process.exit(0);
}

// a type's name the same whichever way a schema spells it: pkg/msg/Name or pkg/Name
const canonical = (name) => (name ?? "").replace("/msg/", "/");

// per type: the fields in wire order, and the constants as a sorted list (rosbags writes a type's
// constants before its fields, Foxglove's generator where they stand; the layout is the same)
function definitions(text) {
  const out = {};
  for (const d of parse(text, { ros2: true })) {
    const fields = d.definitions.filter((f) => !f.isConstant).map((f) => [
      canonical(f.type), f.name, f.isArray ?? false, f.arrayLength ?? null, f.isComplex ?? false]);
    const constants = d.definitions.filter((f) => f.isConstant).map((f) => `${f.type} ${f.name}=${f.value}`).sort();
    out[canonical(d.name) || "ROOT"] = JSON.stringify({ fields, constants });
  }
  return out;
}

// every type of Foxglove's schema is in ours with the same layout; ours may spell out more (it
// lists builtin_interfaces/Time and Duration, which @foxglove/rosmsg treats as primitives anyway)
function sameDefinitions(ours, theirs) {
  const [a, b] = [definitions(ours), definitions(theirs)];
  return Object.keys(b).every((name) => a[name] === b[name]) &&
    Object.keys(a).every((name) => name in b || name.startsWith("builtin_interfaces/"));
}

const path = process.argv[2];
const handle = await open(path, "r");
const size = (await handle.stat()).size;
const readable = {
  size: async () => BigInt(size),
  read: async (offset, length) => {
    const buffer = new Uint8Array(Number(length));
    await handle.read(buffer, 0, Number(length), Number(offset));
    return buffer;
  },
};
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers: await loadDecompressHandlers() });
const channels = {};
const readers = new Map();
for (const [id, channel] of reader.channelsById) {
  const schema = reader.schemasById.get(channel.schemaId);
  const entry = {
    schemaName: schema?.name ?? null, schemaEncoding: schema?.encoding ?? null,
    messageEncoding: channel.messageEncoding, count: 0, decoded: 0, error: null,
  };
  channels[channel.topic] = entry;
  try {
    const text = new TextDecoder().decode(schema.data);
    readers.set(id, new MessageReader(parse(text, { ros2: true })));
    if (channel.topic === "/biobiped/scene") {
      entry.sceneSchemaMatches = sameDefinitions(text, foxgloveScene);
    }
  } catch (err) {
    entry.error = `schema: ${err}`;
  }
}
const scene = [];
for await (const message of reader.readMessages()) {
  const channel = reader.channelsById.get(message.channelId);
  const entry = channels[channel.topic];
  entry.count += 1;
  const messageReader = readers.get(message.channelId);
  if (messageReader === undefined) {
    continue;
  }
  try {
    const decoded = messageReader.readMessage(message.data);
    entry.decoded += 1;
    if (channel.topic === "/biobiped/scene") {
      const e = decoded.entities[0];
      scene.push({
        logTime: Number(message.logTime),
        stamp: e.timestamp.sec * 1e9 + e.timestamp.nanosec,
        frameId: e.frame_id, id: e.id, cubes: e.cubes.length, lines: e.lines.length, arrows: e.arrows.length,
        trunkZ: e.cubes[0]?.pose.position.z ?? null,
        lineColors: e.lines.map((l) => [l.color.r, l.color.g, l.color.b]),
        linePoints: e.lines.map((l) => l.points.length),
      });
    }
  } catch (err) {
    entry.error ??= `message at ${message.logTime}: ${err}`;
  }
}
await handle.close();
process.stdout.write(JSON.stringify({ channels, scene }));
