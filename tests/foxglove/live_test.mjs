// swarm-foxglove against the running system (started by test_foxglove_system.cpp), as Foxglove connects:
// @foxglove/ws-protocol's FoxgloveClient over `ws`. Client A subscribes to the scene and checks each
// message decodes (JSON, entities present) and that the robots move; client B subscribes to every
// channel, then stops reading for SLOW_S seconds (its socket paused) while A's rate and freshness are
// measured against a baseline taken before. Prints `mark NAME` at each phase (the C++ side measures the
// bus then), `LIVE|...` figures, and `ok` at the end; exits 1 with the reason on a failed check.
//   node live_test.mjs URL PREFIX [SLOW_S]
import { connect as connectTo, figures, fmt, nowNs, packages, sleep } from './viewer.mjs';

const [url, prefix, slowArg] = process.argv.slice(2);
const slowS = Number(slowArg ?? 5);
const pkgs = packages(prefix);
const connect = (name) => connectTo(pkgs, url, name);

const SCENE = '/jetswarm/scene';
const fail = (why) => {
  console.log(`FAIL ${why}`);
  process.exit(1);
};
setTimeout(() => fail('the test took over 45 s'), 45000).unref();

// Every {x, y} of a "position" in one entity, for the movement check whatever its primitives are.
function positions(node, out = []) {
  if (node && typeof node === 'object') {
    if (node.position && typeof node.position.x === 'number') out.push([node.position.x, node.position.y]);
    for (const v of Object.values(node)) positions(v, out);
  }
  return out;
}

const a = await connect('A');
if (a.serverInfo?.name !== 'swarm-foxglove') fail(`A: serverInfo ${JSON.stringify(a.serverInfo)}`);
const scene = a.channels.get(SCENE);
if (!scene) fail(`no ${SCENE} advertised (got ${[...a.channels.keys()].join(', ')})`);
if (scene.encoding !== 'json' || scene.schemaEncoding !== 'jsonschema' || scene.schemaName !== 'foxglove.SceneUpdate')
  fail(`${SCENE} advertised as ${JSON.stringify({ ...scene, schema: undefined })}`);
JSON.parse(scene.schema);  // the JSON Schema itself is JSON
const sceneSub = a.client.subscribe(scene.id);

// Baseline: 3 s of A alone.
await sleep(500);
const baseFrom = nowNs();
await sleep(3000);
const baseTo = nowNs();

// Every scene message decodes, names its entities, and the robots' positions change.
const decoder = new TextDecoder();
const first = new Map();
let maxMove = 0;
let maxEntities = 0;
for (const m of a.received) {
  if (m.sub !== sceneSub) fail(`A: a message for subscription ${m.sub}`);
  const update = JSON.parse(decoder.decode(m.data));
  if (!Array.isArray(update.entities) || update.entities.length === 0) fail('a scene update without entities');
  // Whole: a client may miss updates (the rate limit, a slow socket), so each deletes all first.
  if (!update.deletions?.some((d) => d.type === 1))
    fail(`a scene update that does not delete all first: deletions ${JSON.stringify(update.deletions).slice(0, 200)}`);
  maxEntities = Math.max(maxEntities, update.entities.length);
  for (const e of update.entities) {
    const p = positions(e)[0];
    if (!p) continue;
    if (!first.has(e.id)) first.set(e.id, p);
    const [x0, y0] = first.get(e.id);
    maxMove = Math.max(maxMove, Math.hypot(p[0] - x0, p[1] - y0));
  }
}
console.log(`scene: ${a.received.length} messages, up to ${maxEntities} entities, the most moved ${maxMove.toFixed(3)} m`);
if (maxEntities < 3) fail(`at most ${maxEntities} entities in a scene (3 robots at least)`);
if (maxMove < 0.02) fail(`no entity moved more than ${maxMove.toFixed(3)} m in 3.5 s (the robots drive)`);

// B subscribes to every channel, takes its first messages, then stops reading.
const b = await connect('B');
for (const ch of b.channels.values()) b.client.subscribe(ch.id);
await sleep(500);
if (b.received.length === 0) fail('B received nothing before pausing');
const bBefore = b.received.length;
b.ws._socket.pause();
console.log('mark slow-start');
const slowFrom = nowNs();
await sleep(slowS * 1000);
const slowTo = nowNs();
console.log('mark slow-end');
b.ws._socket.resume();
await sleep(1500);
const bAfter = b.received.length;

const base = figures(a.received, baseFrom, baseTo);
const slow = figures(a.received, slowFrom, slowTo);
console.log(`LIVE|client A alone|${fmt(base)}`);
console.log(`LIVE|client A, B not reading ${slowS} s|${fmt(slow)}`);
console.log(`LIVE|client B|${bBefore} before the pause, ${bAfter - bBefore} after it`);
// At most 30 Hz a channel (a 10% margin for the window's edges).
if (base.hz > 33) fail(`A got ${base.hz.toFixed(1)} scene messages a second (at most 30)`);
// Not delayed by B: A keeps at least half its rate, and no message older than 1 s (at 30 Hz, 30
// messages; a blocked server would have held them for B's 5 s).
if (slow.hz < 0.5 * base.hz) fail(`A's rate fell from ${base.hz.toFixed(1)} to ${slow.hz.toFixed(1)} Hz while B did not read`);
if (!(slow.max < 1000)) fail(`A got a message ${slow.max.toFixed(0)} ms old while B did not read`);
if (bAfter <= bBefore) fail('B got nothing once it read again');
a.client.close();
b.client.close();
console.log('ok');
process.exit(0);
