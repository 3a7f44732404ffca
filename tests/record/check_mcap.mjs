// Reads a swarm-record file back with @mcap/core (the reference TypeScript implementation) and
// checks it against the expectations the end-to-end test passes in.
//   node check_mcap.mjs NODE_MODULES_DIR FILE.mcap EXPECT.json
// EXPECT.json: {"exact": {"poses": 200, ...}, "at_least": {"test/warmup": 1},
//               "schemas": {"poses": "jetswarm.wire.Poses", ...}, "no_schema": ["test/warmup"]}
// Prints one JSON line of findings; exits 1 with "FAIL: ..." lines on any mismatch.
import { readFileSync, writeFileSync, rmSync } from "node:fs";
import { createRequire } from "node:module";
import path from "node:path";

const [modules, file, expectFile] = process.argv.slice(2);
const require = createRequire(path.join(modules, "noop.js"));
let core;
try {
  core = require("@mcap/core");
} catch (e) {
  console.log(`FAIL: cannot load @mcap/core from ${modules}: ${e.message}`);
  process.exit(1);
}
const { McapIndexedReader, McapStreamReader } = core;
const expect = JSON.parse(readFileSync(expectFile, "utf8"));
const bytes = new Uint8Array(readFileSync(file));
const failures = [];
const fail = (msg) => failures.push(msg);

function streamRead(data) {
  const reader = new McapStreamReader({ includeChunks: true });
  reader.append(data);
  const counts = {};
  const channels = new Map();
  let messages = 0;
  let inLastChunk = 0;
  for (let r; (r = reader.nextRecord()); ) {
    if (r.type === "Chunk") inLastChunk = 0;
    if (r.type === "Channel") channels.set(r.id, r.topic);
    if (r.type === "Message") {
      const topic = channels.get(r.channelId);
      counts[topic] = (counts[topic] ?? 0) + 1;
      ++messages;
      ++inLastChunk;
    }
  }
  return { counts, messages, inLastChunk, done: reader.done() };
}

const readable = {
  size: async () => BigInt(bytes.length),
  read: async (offset, size) => bytes.subarray(Number(offset), Number(offset + size)),
};

const indexed = await McapIndexedReader.Initialize({ readable });  // checks footer and summary CRC
const byTopic = new Map([...indexed.channelsById.values()].map((c) => [c.topic, c]));
const stats = indexed.statistics;
if (!stats) fail("no Statistics record");

for (const [topic, schemaName] of Object.entries(expect.schemas ?? {})) {
  const c = byTopic.get(topic);
  if (!c) {
    fail(`no channel for ${topic}`);
    continue;
  }
  const s = indexed.schemasById.get(c.schemaId);
  if (!s) fail(`${topic}: schema ${c.schemaId} missing`);
  else {
    if (s.name !== schemaName) fail(`${topic}: schema name ${s.name}, expected ${schemaName}`);
    if (s.encoding !== "flatbuffer") fail(`${topic}: schema encoding '${s.encoding}'`);
    if (!(s.data.length > 0)) fail(`${topic}: empty schema data`);
  }
  if (c.messageEncoding !== "flatbuffer") fail(`${topic}: message encoding '${c.messageEncoding}'`);
}
for (const topic of expect.no_schema ?? []) {
  const c = byTopic.get(topic);
  if (!c) fail(`no channel for ${topic}`);
  else if (c.schemaId !== 0) fail(`${topic}: schema ${c.schemaId}, expected none (0)`);
}

// Message counts three ways: the statistics, an indexed read, a streaming read.
const indexedCounts = {};
let indexedTotal = 0;
for await (const m of indexed.readMessages()) {
  const topic = indexed.channelsById.get(m.channelId).topic;
  indexedCounts[topic] = (indexedCounts[topic] ?? 0) + 1;
  ++indexedTotal;
}
const full = streamRead(bytes);
if (!full.done) fail("stream reader: file not complete");
if (stats && Number(stats.messageCount) !== indexedTotal)
  fail(`statistics say ${stats.messageCount} messages, indexed read found ${indexedTotal}`);
if (full.messages !== indexedTotal) fail(`stream read ${full.messages} messages, indexed ${indexedTotal}`);
for (const c of indexed.channelsById.values()) {
  const n = Number(stats?.channelMessageCounts.get(c.id) ?? -1);
  if (n !== (indexedCounts[c.topic] ?? 0)) fail(`${c.topic}: statistics ${n}, read ${indexedCounts[c.topic] ?? 0}`);
}
for (const [topic, n] of Object.entries(expect.exact ?? {}))
  if ((indexedCounts[topic] ?? 0) !== n) fail(`${topic}: ${indexedCounts[topic] ?? 0} messages, expected ${n}`);
for (const [topic, n] of Object.entries(expect.at_least ?? {}))
  if ((indexedCounts[topic] ?? 0) < n) fail(`${topic}: ${indexedCounts[topic] ?? 0} messages, expected >= ${n}`);

// Cut the file in the middle of its last chunk, as a crash would: the stream reader still gets
// every message of the earlier chunks.
const chunks = [...indexed.chunkIndexes].sort((a, b) => Number(a.chunkStartOffset - b.chunkStartOffset));
let truncated = null;
if (chunks.length < 2) fail(`only ${chunks.length} chunk(s): cannot test truncation`);
else {
  const last = chunks[chunks.length - 1];
  const cut = Number(last.chunkStartOffset + last.chunkLength / 2n);
  const cutFile = `${file}.cut.mcap`;
  writeFileSync(cutFile, bytes.subarray(0, cut));
  const part = streamRead(new Uint8Array(readFileSync(cutFile)));
  rmSync(cutFile);
  const want = indexedTotal - full.inLastChunk;
  if (part.done) fail("cut file reported complete");
  if (part.messages !== want) fail(`cut file: ${part.messages} messages, expected ${want}`);
  if (!(want > 0)) fail("cut file: nothing before the last chunk");
  truncated = { cut_at: cut, messages: part.messages, lost: full.inLastChunk };
}

console.log(
  JSON.stringify({
    library: indexed.header.library,
    chunks: chunks.length,
    schemas: indexed.schemasById.size,
    channels: Object.fromEntries([...byTopic].map(([t, c]) => [t, indexedCounts[t] ?? 0])),
    messages: indexedTotal,
    bytes: bytes.length,
    truncated,
  }),
);
for (const f of failures) console.log(`FAIL: ${f}`);
process.exit(failures.length ? 1 : 0);
