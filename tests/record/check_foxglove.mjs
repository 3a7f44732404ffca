// Reads the Foxglove channels of an MCAP file (swarm-record's or swarm-sim run --mcap's) with @mcap/core,
// decodes every message and validates it with ajv against the JSON Schema that @foxglove/schemas
// generates (not the copy checked in under shared/foxglove/schemas; for our own jetswarm.* schemas,
// the one in the file), then checks what the scene must show.
//   node check_foxglove.mjs NODE_MODULES_DIR FILE.mcap EXPECT.json
// EXPECT.json: {"robots": 3, "obstacles": 1, "goal": true, "setpoints": true, "plots": true}
//   robots     every scene after the first poses frame has exactly this many robot entities (and /tf
//              this many transforms)
//   obstacles  the last scene has at least this many obstacle entities
//   goal       some scene shows a goal or a path
//   setpoints  some scene shows a formation's set points
//   plots      some formation_error message has a follower and some speed message a robot
// Prints one JSON line of findings; exits 1 with "FAIL: ..." lines on any mismatch.
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import path from "node:path";
import { isDeepStrictEqual } from "node:util";

const [modules, file, expectFile] = process.argv.slice(2);
const require = createRequire(path.join(path.resolve(modules), "node_modules", "noop.js"));
let core, internal, Ajv;
try {
  core = require("@mcap/core");
  internal = require("@foxglove/schemas/internal");
  Ajv = require("ajv");
} catch (e) {
  console.log(`FAIL: cannot load @mcap/core, @foxglove/schemas or ajv from ${modules}: ${e.message}`);
  process.exit(1);
}
const expect = JSON.parse(readFileSync(expectFile, "utf8"));
const bytes = new Uint8Array(readFileSync(file));
const failures = [];
const fail = (msg) => failures.length < 50 && failures.push(msg);

// Our messages carry only fields the schema names: a misspelt field would be silently ignored by
// Foxglove, so the schema used here forbids any other.
function closed(schema) {
  if (Array.isArray(schema)) return schema.map(closed);
  if (schema === null || typeof schema !== "object") return schema;
  const out = Object.fromEntries(Object.entries(schema).map(([k, v]) => [k, closed(v)]));
  if (out.type === "object" && out.properties && !("additionalProperties" in out)) out.additionalProperties = false;
  return out;
}

const ajv = new Ajv({ allErrors: true, strict: false });
const readable = {
  size: async () => BigInt(bytes.length),
  read: async (offset, size) => bytes.subarray(Number(offset), Number(offset + size)),
};
const reader = await core.McapIndexedReader.Initialize({ readable });
const decoder = new TextDecoder();

const validators = new Map(); // channel id -> {topic, schema name, validate}
for (const c of reader.channelsById.values()) {
  const s = reader.schemasById.get(c.schemaId);
  if (!s || s.encoding !== "jsonschema") continue;
  if (c.messageEncoding !== "json") fail(`${c.topic}: message encoding '${c.messageEncoding}', expected json`);
  const inFile = JSON.parse(decoder.decode(s.data));
  let reference = inFile;
  if (s.name.startsWith("foxglove.")) {
    const def = internal.foxgloveMessageSchemas[s.name.slice("foxglove.".length)];
    if (!def) {
      fail(`${c.topic}: ${s.name} is not a schema of @foxglove/schemas`);
      continue;
    }
    reference = internal.generateJsonSchema(def);
    if (!isDeepStrictEqual(inFile, reference))
      fail(`${c.topic}: the file's ${s.name} differs from @foxglove/schemas' (run shared/foxglove/generate-schemas)`);
  }
  validators.set(c.id, { topic: c.topic, schema: s.name, validate: ajv.compile(closed(reference)) });
}
for (const [topic, schema] of [
  ["/jetswarm/scene", "foxglove.SceneUpdate"],
  ["/tf", "foxglove.FrameTransforms"],
  ["/jetswarm/formation_error", "jetswarm.FormationError"],
  ["/jetswarm/speed", "jetswarm.RobotSpeeds"],
]) {
  const v = [...validators.values()].find((x) => x.topic === topic);
  if (!v) fail(`no channel ${topic}`);
  else if (v.schema !== schema) fail(`${topic}: schema ${v.schema}, expected ${schema}`);
}

const counts = {};
const ns = (t) => BigInt(t.sec) * 1000000000n + BigInt(t.nsec);
let scenes = 0;
let robotsSeen = new Set();
let lastScene = null;
let goal = false;
let setpoints = false;
let errorRows = 0;
let speedRows = 0;
const lastTf = new Map(); // child frame -> ns
let lastLog = new Map(); // channel -> log time
for await (const m of reader.readMessages()) {
  const v = validators.get(m.channelId);
  if (!v) continue;
  counts[v.topic] = (counts[v.topic] ?? 0) + 1;
  const prevLog = lastLog.get(m.channelId);
  if (prevLog !== undefined && m.logTime < prevLog) fail(`${v.topic}: log time goes back at message ${counts[v.topic]}`);
  lastLog.set(m.channelId, m.logTime);
  let msg;
  try {
    msg = JSON.parse(decoder.decode(m.data));
  } catch (e) {
    fail(`${v.topic} #${counts[v.topic]}: not JSON: ${e.message}`);
    continue;
  }
  if (!v.validate(msg)) {
    fail(`${v.topic} #${counts[v.topic]}: ${ajv.errorsText(v.validate.errors)}`);
    continue;
  }
  if (v.topic === "/jetswarm/scene") {
    ++scenes;
    const ids = msg.entities.map((e) => e.id);
    const robots = ids.filter((id) => id.startsWith("robot/"));
    robots.forEach((id) => robotsSeen.add(id));
    if (expect.robots !== undefined && robots.length !== expect.robots)
      fail(`scene #${scenes}: ${robots.length} robot entities, expected ${expect.robots}`);
    if (ids.some((id) => id.startsWith("goal/") || id.startsWith("path/"))) goal = true;
    if (msg.entities.some((e) => e.id.startsWith("formation/") && e.lines.length > 0)) setpoints = true;
    lastScene = ids;
  } else if (v.topic === "/tf") {
    if (expect.robots !== undefined && msg.transforms.length !== expect.robots)
      fail(`/tf #${counts[v.topic]}: ${msg.transforms.length} transforms, expected ${expect.robots}`);
    for (const t of msg.transforms) {
      if (t.parent_frame_id !== "floor") fail(`/tf: parent frame ${t.parent_frame_id}`);
      const at = ns(t.timestamp);
      const before = lastTf.get(t.child_frame_id);
      if (before !== undefined && at <= before)
        fail(`/tf: ${t.child_frame_id} at ${at} ns after ${before} ns: not increasing`);
      lastTf.set(t.child_frame_id, at);
    }
  } else if (v.topic === "/jetswarm/formation_error") {
    errorRows += msg.robots.length;
  } else if (v.topic === "/jetswarm/speed") {
    speedRows += msg.robots.length;
  }
}

if (scenes === 0) fail("no scene message");
if (expect.robots !== undefined && robotsSeen.size !== expect.robots)
  fail(`${robotsSeen.size} distinct robots in the scenes, expected ${expect.robots}`);
const obstacles = (lastScene ?? []).filter((id) => id.startsWith("obstacle/")).length;
if (expect.obstacles !== undefined && obstacles < expect.obstacles)
  fail(`last scene: ${obstacles} obstacles, expected at least ${expect.obstacles}`);
if (expect.goal && !goal) fail("no scene shows a goal or a path");
if (expect.setpoints && !setpoints) fail("no scene shows a formation's set points");
if (expect.plots && !(errorRows > 0)) fail("no follower in any formation_error message");
if (expect.plots && !(speedRows > 0)) fail("no robot in any speed message");

console.log(
  JSON.stringify({
    messages: counts,
    robots: [...robotsSeen].sort(),
    obstacles,
    goal,
    setpoints,
    error_rows: errorRows,
    speed_rows: speedRows,
    frames: lastTf.size,
  }),
);
for (const f of failures) console.log(`FAIL: ${f}`);
process.exit(failures.length ? 1 : 0);
