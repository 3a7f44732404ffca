// A Foxglove viewer for the live tests (live_test.mjs, hostile_test.mjs): @foxglove/ws-protocol's
// FoxgloveClient over `ws`, as Foxglove itself connects, and the figures of what it received.
import { createRequire } from 'node:module';
import { join } from 'node:path';

// The pinned packages under PREFIX/node_modules (installed by npm_install.sh).
export function packages(prefix) {
  const require = createRequire(join(prefix, 'node_modules', 'x.js'));
  return { FoxgloveClient: require('@foxglove/ws-protocol').FoxgloveClient, WebSocket: require('ws') };
}

export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
export const nowNs = () => BigInt(Date.now()) * 1000000n;  // CLOCK_REALTIME, as the server's log times

// A FoxgloveClient on a `ws` socket; resolves once the channels are advertised.
export function connect({ FoxgloveClient, WebSocket }, url, name) {
  return new Promise((resolve, reject) => {
    const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
    const client = new FoxgloveClient({ ws });
    const c = { name, ws, client, channels: new Map(), received: [], serverInfo: null };
    client.on('serverInfo', (info) => (c.serverInfo = info));
    client.on('error', (e) => reject(new Error(`${name}: ${e?.message ?? e}`)));
    client.on('advertise', (channels) => {
      for (const ch of channels) c.channels.set(ch.topic, ch);
      resolve(c);
    });
    client.on('message', (m) => c.received.push({ at: nowNs(), sub: m.subscriptionId, logNs: m.timestamp, data: m.data }));
    setTimeout(() => reject(new Error(`${name}: no advertise in 5 s`)), 5000).unref();
  });
}

// Rate and delivery age of the messages received in [from, to) (realtime ns).
export function figures(msgs, from, to) {
  const inWindow = msgs.filter((m) => m.at >= from && m.at < to);
  const ages = inWindow.map((m) => Number(m.at - m.logNs) / 1e6).sort((a, b) => a - b);
  const q = (p) => (ages.length ? ages[Math.min(ages.length - 1, Math.floor(p * ages.length))] : NaN);
  return { n: inWindow.length, hz: inWindow.length / (Number(to - from) / 1e9), p50: q(0.5), max: ages.at(-1) ?? NaN };
}

export const fmt = (f) => `${f.hz.toFixed(1)} Hz|p50 age ${f.p50.toFixed(1)} ms|max age ${f.max.toFixed(1)} ms`;
