// Hostile clients against a running swarm-foxglove (started by test_foxglove_hostile.cpp), while viewer A
// (FoxgloveClient, subscribed to the scene) watches: one after the other, on a raw `ws` socket each,
//   big     one 20 MB text message of '['            -> closed 1009 (over the 64 KiB message limit)
//   deep    60000 '[' (under the size limit)         -> closed 1008 (nested deeper than 16)
//   status  10000 unsupported ops, 4 KiB each, not reading the status replies -> closed 1008 (over its budget)
//   ping    100000 pings of 125 bytes, not reading the pongs                 -> closed 1008 (over its budget)
// A "not reading" attacker pauses its socket while it sends and for 1.5 s after, then reads to see the
// close. The server drops the connection right after its close frame (websocketpp does for 1008 and 1009),
// so a client with data still in flight may see the reset first: 1006. Which limit closed each one, the
// C++ side reads in the server's log and counts. Then a new viewer C
// must get the channels and messages. The attackers run on a worker thread: their sends block a JavaScript
// thread for a second at times, which must not pass for the server's delay of A. Prints `mark NAME` before
// each attack (the C++ side reads the server's memory then), `LIVE|...` figures, `ok` at the end; exits 1
// with the reason on a failed check.
//   node hostile_test.mjs URL PREFIX [ONLY]
import { isMainThread, parentPort, Worker, workerData } from 'node:worker_threads';

import { connect, figures, fmt, nowNs, packages, sleep } from './viewer.mjs';

const [url, prefix, only] = isMainThread ? process.argv.slice(2) : workerData;  // ONLY: some of the attacks
const pkgs = packages(prefix);
const fail = (why) => {
  console.log(`FAIL ${why}`);
  process.exit(1);
};

// A plain WebSocket with the Foxglove subprotocol; resolves once open. `closed` resolves with the close code.
function attacker() {
  return new Promise((resolve, reject) => {
    const ws = new pkgs.WebSocket(url, [pkgs.FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
    ws.on('error', () => {});  // a send after the server closed; the close code is what counts
    const closed = new Promise((r) => ws.on('close', (code) => r(code)));
    ws.on('open', () => resolve({ ws, closed }));
    setTimeout(() => reject(new Error('an attacker could not connect in 5 s')), 5000).unref();
  });
}

// Runs `send(ws)`; a `deaf` attacker reads nothing meanwhile and for 1.5 s after. The close code, or a
// failure when the server has not closed it within 5 s.
async function attack(name, send, deaf, expected) {
  if (only && !only.split(',').includes(name)) return;
  console.log(`mark ${name}`);
  const { ws, closed } = await attacker();
  const t0 = Date.now();
  if (deaf) ws._socket.pause();
  send(ws);
  if (deaf) {
    await sleep(1500);
    ws._socket.resume();
  }
  const code = await Promise.race([closed, sleep(5000).then(() => 'open')]);
  console.log(`LIVE|attack ${name}|closed ${code} after ${Date.now() - t0} ms`);
  ws.terminate();
  if (!expected.includes(code)) throw new Error(`${name}: closed with ${code}, expected ${expected.join(' or ')}`);
}

async function attacks() {
  await attack('big', (ws) => ws.send('['.repeat(20_000_000)), false, [1009, 1006]);
  await attack('deep', (ws) => ws.send('['.repeat(60_000)), false, [1008]);
  const status = JSON.stringify({ op: 'x'.repeat(4096) });  // each answered by a status naming the op
  await attack('status', (ws) => { for (let i = 0; i < 10000; ++i) ws.send(status); }, true, [1008, 1006]);
  const payload = Buffer.alloc(125, 0x70);  // the largest a control frame carries, echoed in each pong
  await attack('ping', (ws) => { for (let i = 0; i < 100000; ++i) ws.ping(payload); }, true, [1008, 1006]);
}

if (!isMainThread) {
  parentPort.postMessage(await attacks().then(() => 'done', (e) => e.message));
  process.exit(0);
}
setTimeout(() => fail('the test took over 40 s'), 40000).unref();

const a = await connect(pkgs, url, 'A');
const scene = a.channels.get('/jetswarm/scene');
if (!scene) fail('no /jetswarm/scene advertised');
a.client.subscribe(scene.id);
await sleep(500);
const baseFrom = nowNs();
await sleep(2000);
const baseTo = nowNs();

const attackFrom = nowNs();
const worker = new Worker(new URL(import.meta.url), { workerData: [url, prefix, only] });
const result = await new Promise((resolve) => {
  worker.on('message', resolve);
  worker.on('error', (e) => resolve(e.message));
});
const attackTo = nowNs();
if (result !== 'done') fail(result);
console.log('mark attacks-done');

const base = figures(a.received, baseFrom, baseTo);
const during = figures(a.received, attackFrom, attackTo);
console.log(`LIVE|viewer A alone|${fmt(base)}`);
console.log(`LIVE|viewer A during the attacks (${(Number(attackTo - attackFrom) / 1e9).toFixed(1)} s)|${fmt(during)}`);

// A new viewer is served at once: the channels, then messages.
const c = await connect(pkgs, url, 'C');
c.client.subscribe(c.channels.get('/jetswarm/scene').id);
await sleep(1000);
console.log(`LIVE|viewer C, new after the attacks|${c.received.length} messages in 1 s`);
if (c.received.length === 0) fail('a new viewer got no message in 1 s after the attacks');
// A keeps at least half its rate and gets no message older than 1 s: a server busy with an attacker (or
// queueing for it) would have held A's messages for seconds (7 s old before these limits).
if (during.hz < 0.5 * base.hz) fail(`A's rate fell from ${base.hz.toFixed(1)} to ${during.hz.toFixed(1)} Hz`);
if (!(during.max < 1000)) fail(`A got a message ${during.max.toFixed(0)} ms old during the attacks`);
console.log(`FAULT_AGE ${during.max.toFixed(1)}`);
a.client.close();
c.client.close();
console.log('ok');
process.exit(0);
