// Draws one foxglove.SceneUpdate of an MCAP recording, seen from above, in headless Chromium and saves
// a PNG: what Foxglove's 3D panel would show of the scene (Foxglove itself cannot be installed here).
//   node foxglove_snapshot.mjs NODE_PREFIX FILE.mcap OUT.png [AT_FRACTION]
// NODE_PREFIX holds @mcap/core and playwright-core (node_modules/). AT_FRACTION (0..1, default 0.9) picks
// the scene message at that fraction of the recording. Frames: entities in a robot's frame are placed
// by the newest foxglove.FrameTransforms at or before the scene. Prints one JSON line of what it drew;
// exits 1 when the file has no scene.
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import path from "node:path";

const [prefix, file, out, atArg] = process.argv.slice(2);
if (!prefix || !file || !out) {
  console.error("usage: node foxglove_snapshot.mjs NODE_PREFIX FILE.mcap OUT.png [AT_FRACTION]");
  process.exit(2);
}
const require = createRequire(path.join(prefix, "node_modules", "noop.js"));
const { McapStreamReader } = require("@mcap/core");
const { chromium } = require("playwright-core");
const at = atArg === undefined ? 0.9 : Number(atArg);

const reader = new McapStreamReader();
reader.append(new Uint8Array(readFileSync(file)));
const channels = new Map();
const scenes = [];
const tfs = [];
const decoder = new TextDecoder();
for (let r; (r = reader.nextRecord()); ) {
  if (r.type === "Schema") continue;
  if (r.type === "Channel") channels.set(r.id, r);
  if (r.type !== "Message") continue;
  const ch = channels.get(r.channelId);
  if (!ch || ch.messageEncoding !== "json") continue;
  if (ch.topic === "/jetswarm/scene") scenes.push({ t: r.logTime, m: JSON.parse(decoder.decode(r.data)) });
  if (ch.topic === "/tf") tfs.push({ t: r.logTime, m: JSON.parse(decoder.decode(r.data)) });
}
if (scenes.length === 0) {
  console.log(`FAIL: no /jetswarm/scene message in ${file}`);
  process.exit(1);
}
const pick = scenes[Math.min(scenes.length - 1, Math.max(0, Math.floor(at * (scenes.length - 1))))];
// The newest transform of each child frame at or before the scene.
const frames = {};
for (const { t, m } of tfs) {
  if (t > pick.t) break;
  for (const tr of m.transforms ?? []) frames[tr.child_frame_id] = tr;
}

// The scene as Foxglove holds it then: an entity stays until an update deletes or replaces it (the
// trails are resent only once a second), so every update up to the picked one is applied.
const held = new Map();
for (const { t, m } of scenes) {
  if (t > pick.t) break;
  for (const d of m.deletions ?? []) d.type === 1 ? held.clear() : held.delete(d.id);
  for (const e of m.entities ?? []) held.set(e.id, e);
}

const page_js = `
const scene = ${JSON.stringify({ entities: [...held.values()] })};
const frames = ${JSON.stringify(frames)};
const yaw = (q) => Math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z));
// A pose in the floor frame: compose up the frame chain (translation + yaw; the floor is flat).
function toFloor(frame, p, th) {
  for (let i = 0; i < 8 && frame && frames[frame]; ++i) {
    const tr = frames[frame], a = yaw(tr.rotation);
    [p, th] = [{x: tr.translation.x + Math.cos(a) * p.x - Math.sin(a) * p.y,
                y: tr.translation.y + Math.sin(a) * p.x + Math.cos(a) * p.y}, th + a];
    frame = tr.parent_frame_id;
  }
  return [p, th];
}
const shapes = [];
const counts = {entities: 0, arrows: 0, cubes: 0, spheres: 0, cylinders: 0, lines: 0, texts: 0};
for (const e of scene.entities ?? []) {
  ++counts.entities;
  const place = (pose) => toFloor(e.frame_id, pose.position, yaw(pose.orientation));
  for (const k of ["arrows", "cubes", "spheres", "cylinders", "texts"])
    for (const s of e[k] ?? []) { ++counts[k]; shapes.push({k, s, at: place(s.pose)}); }
  for (const s of e.lines ?? []) {
    ++counts.lines;
    const [o, a] = place(s.pose);
    const pts = (s.points ?? []).map((q) => ({x: o.x + Math.cos(a) * q.x - Math.sin(a) * q.y, y: o.y + Math.sin(a) * q.x + Math.cos(a) * q.y}));
    shapes.push({k: "lines", s, pts});
  }
}
// Fit the view to everything drawn.
let lo = {x: Infinity, y: Infinity}, hi = {x: -Infinity, y: -Infinity};
const grow = (p, r = 0) => { lo.x = Math.min(lo.x, p.x - r); lo.y = Math.min(lo.y, p.y - r); hi.x = Math.max(hi.x, p.x + r); hi.y = Math.max(hi.y, p.y + r); };
for (const sh of shapes) (sh.pts ?? [sh.at[0]]).forEach((p) => grow(p, sh.s.size ? Math.max(sh.s.size.x, sh.s.size.y) / 2 : 0));
const cv = document.getElementById("c"), g = cv.getContext("2d");
const W = cv.width, H = cv.height, margin = 40;
const scale = Math.min((W - 2 * margin) / Math.max(hi.x - lo.x, 0.5), (H - 2 * margin) / Math.max(hi.y - lo.y, 0.5));
const X = (p) => margin + (p.x - lo.x) * scale, Y = (p) => H - margin - (p.y - lo.y) * scale;
const rgba = (c) => c ? \`rgba(\${Math.round(c.r * 255)},\${Math.round(c.g * 255)},\${Math.round(c.b * 255)},\${c.a ?? 1})\` : "#888";
g.fillStyle = "#1b1f24"; g.fillRect(0, 0, W, H);
// A 1 m grid, as Foxglove's 3D panel draws one.
g.strokeStyle = "#2c333b"; g.lineWidth = 1;
for (let x = Math.floor(lo.x); x <= hi.x; ++x) { g.beginPath(); g.moveTo(X({x, y: lo.y}), Y({x, y: lo.y})); g.lineTo(X({x, y: hi.y}), Y({x, y: hi.y})); g.stroke(); }
for (let y = Math.floor(lo.y); y <= hi.y; ++y) { g.beginPath(); g.moveTo(X({x: lo.x, y}), Y({x: lo.x, y})); g.lineTo(X({x: hi.x, y}), Y({x: hi.x, y})); g.stroke(); }
const order = {lines: 0, cylinders: 1, spheres: 2, cubes: 3, arrows: 4, texts: 5};
shapes.sort((a, b) => order[a.k] - order[b.k]);
for (const {k, s, at, pts} of shapes) {
  g.fillStyle = g.strokeStyle = rgba(s.color);
  if (k === "lines") {
    g.lineWidth = Math.max(1, (s.thickness ?? 0.01) * (s.scale_invariant ? 1 : scale));
    g.beginPath();
    if (s.type === 2) for (let i = 0; i + 1 < pts.length; i += 2) { g.moveTo(X(pts[i]), Y(pts[i])); g.lineTo(X(pts[i + 1]), Y(pts[i + 1])); }
    else { pts.forEach((p, i) => i ? g.lineTo(X(p), Y(p)) : g.moveTo(X(p), Y(p))); if (s.type === 1) g.closePath(); }
    g.stroke();
    continue;
  }
  const [p, th] = at;
  if (k === "cylinders" || k === "spheres") {
    g.beginPath(); g.ellipse(X(p), Y(p), s.size.x / 2 * scale, s.size.y / 2 * scale, -th, 0, 2 * Math.PI); g.fill();
  } else if (k === "cubes") {
    g.save(); g.translate(X(p), Y(p)); g.rotate(-th); g.fillRect(-s.size.x / 2 * scale, -s.size.y / 2 * scale, s.size.x * scale, s.size.y * scale); g.restore();
  } else if (k === "arrows") {
    const len = ((s.shaft_length ?? 0.1) + (s.head_length ?? 0.03)) * scale;
    g.save(); g.translate(X(p), Y(p)); g.rotate(-th); g.lineWidth = Math.max(1.5, (s.shaft_diameter ?? 0.01) * scale);
    g.beginPath(); g.moveTo(0, 0); g.lineTo(len, 0); g.stroke();
    const hd = Math.max(4, (s.head_diameter ?? 0.03) * scale);
    g.beginPath(); g.moveTo(len + 2, 0); g.lineTo(len - hd, hd / 2); g.lineTo(len - hd, -hd / 2); g.closePath(); g.fill(); g.restore();
  } else if (k === "texts") {
    g.font = \`\${Math.round(s.scale_invariant ? (s.font_size ?? 12) : Math.max(10, (s.font_size ?? 0.1) * scale))}px sans-serif\`;
    g.fillText(s.text, X(p) + 4, Y(p) - 4);
  }
}
g.fillStyle = "#ccc"; g.font = "14px sans-serif";
g.fillText("foxglove.SceneUpdate on /jetswarm/scene, from above (1 m grid): " + counts.entities + " entities", 12, 20);
window.drawn = counts;
`;
const browser = await chromium.launch({ executablePath: process.env.CHROMIUM || "/usr/bin/chromium", args: ["--no-sandbox"] });
try {
  const page = await browser.newPage({ viewport: { width: 1000, height: 700 } });
  await page.setContent('<html><body style="margin:0;background:#111"><canvas id="c" width="1000" height="700"></canvas></body></html>');
  await page.addScriptTag({ content: page_js });
  const drawn = await page.evaluate(() => window.drawn);
  await page.screenshot({ path: out });
  console.log(JSON.stringify({ scene_messages: scenes.length, log_time_ns: String(pick.t), drawn, out }));
} finally {
  await browser.close();
}
