// Formation distances against their set points over the last minute: one band per follower-leader
// pair, each with its own scale (solid: measured l, dashed: set point). The selected group's
// formation only, and at most MAX_BANDS bands (the first pairs by follower; the rest summarised).
import { robotColour, formations } from './map.js';

const WINDOW_S = 60;
const MAX_BANDS = 3;

export class DistancePlots {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.series = new Map();  // "follower<-leader" -> {follower, leader, points: [[t, l, set]]}
    this.group = '';          // whose formation (set by the page)
    this.shownGroup = null;
    this.worst = null;        // the largest |error| now among all pairs: {follower, leader, err}
    new ResizeObserver(() => this.resize()).observe(canvas);
    this.resize();
  }

  resize() {
    const r = this.canvas.getBoundingClientRect();
    this.dpr = window.devicePixelRatio || 1;
    this.canvas.width = Math.max(1, Math.round(r.width * this.dpr));
    this.canvas.height = Math.max(1, Math.round(r.height * this.dpr));
  }

  update(snap) {
    const now = performance.now() / 1000;
    const live = new Set();
    const all = formations(snap);
    const f = all.find((x) => (x.group ?? '') === this.group);
    if (this.shownGroup !== this.group) { this.series.clear(); this.shownGroup = this.group; }
    this.worst = null;
    for (const d of (f && f.distances) || []) {
      if (d.l_m != null && (!this.worst || Math.abs(d.l_m - d.set_m) > Math.abs(this.worst.err)))
        this.worst = { follower: d.follower, leader: d.leader, err: d.l_m - d.set_m };
      const key = `${d.follower}<-${d.leader}`;
      live.add(key);
      let s = this.series.get(key);
      if (!s) this.series.set(key, (s = { follower: d.follower, leader: d.leader, points: [] }));
      const last = s.points[s.points.length - 1];
      if (!last || now - last[0] >= 0.1) s.points.push([now, d.l_m, d.set_m]);  // 10 Hz is plenty for a minute
    }
    for (const [key, s] of this.series) {
      while (s.points.length && s.points[0][0] < now - WINDOW_S) s.points.shift();
      if (!live.has(key) && !s.points.length) this.series.delete(key);
    }
  }

  draw() {
    const { ctx, dpr } = this;
    const w = this.canvas.width, h = this.canvas.height;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = '#0d1014'; ctx.fillRect(0, 0, w, h);
    const every = [...this.series.values()].sort((a, b) => a.follower - b.follower || a.leader - b.leader);
    const series = every.slice(0, MAX_BANDS);
    ctx.font = `${11 * dpr}px system-ui, sans-serif`;
    if (!series.length) {
      ctx.fillStyle = '#6b7683';
      ctx.fillText('no formation with followers yet', 10 * dpr, 20 * dpr);
      return;
    }
    const now = performance.now() / 1000;
    const left = 150 * dpr, right = w - 10 * dpr;
    const band = h / series.length;
    const xOf = (t) => left + ((t - (now - WINDOW_S)) / WINDOW_S) * (right - left);
    series.forEach((s, i) => {
      const top = i * band + 6 * dpr, bottom = (i + 1) * band - 6 * dpr;
      const vals = s.points.flatMap(([, l, set]) => (l == null ? [set] : [l, set]));
      let lo = Math.min(...vals), hi = Math.max(...vals);
      const span = Math.max(hi - lo, 0.02);  // at least 2 cm of scale: noise must not look like a fault
      lo -= span * 0.15; hi += span * 0.15;
      const yOf = (v) => bottom - ((v - lo) / (hi - lo)) * (bottom - top);
      ctx.strokeStyle = '#1c222a'; ctx.lineWidth = 1;
      ctx.strokeRect(left, top, right - left, bottom - top);
      const colour = robotColour(s.follower);
      // set point (dashed), then measurement (solid)
      for (const [idx, dash] of [[2, [5, 4]], [1, []]]) {
        ctx.beginPath();
        let started = false;
        for (const p of s.points) {
          if (p[idx] == null) { started = false; continue; }
          const x = xOf(p[0]), y = yOf(p[idx]);
          started ? ctx.lineTo(x, y) : ctx.moveTo(x, y);
          started = true;
        }
        ctx.setLineDash(dash.map((d) => d * dpr));
        ctx.strokeStyle = idx === 2 ? '#c9d1d9' : colour; ctx.lineWidth = (idx === 2 ? 1.2 : 2) * dpr; ctx.stroke();
      }
      ctx.setLineDash([]);
      const last = s.points[s.points.length - 1];
      ctx.fillStyle = colour;
      ctx.font = `600 ${12 * dpr}px system-ui, sans-serif`;
      ctx.fillText(`l ${s.leader}→${s.follower}`, 8 * dpr, top + 14 * dpr);
      ctx.fillStyle = '#c9d1d9';
      ctx.font = `${11 * dpr}px system-ui, sans-serif`;
      if (last) {
        const err = last[1] == null ? '' : `  err ${((last[1] - last[2]) * 100).toFixed(1)} cm`;
        ctx.fillText(`set ${last[2].toFixed(3)} m${err}`, 8 * dpr, top + 30 * dpr);
      }
      ctx.fillStyle = '#6b7683';
      ctx.fillText(`${hi.toFixed(3)}`, left - 44 * dpr, top + 10 * dpr);
      ctx.fillText(`${lo.toFixed(3)}`, left - 44 * dpr, bottom);
    });
    ctx.fillStyle = '#6b7683';
    if (every.length > series.length) {
      const w = this.worst;
      ctx.fillStyle = '#c9d1d9';
      ctx.fillText(`${series.length} of ${every.length} pairs shown${w ? ` · worst now: l ${w.leader}→${w.follower} err ${(w.err * 100).toFixed(1)} cm` : ''}`,
        left + 60 * dpr, h - 2 * dpr);
      ctx.fillStyle = '#6b7683';
    }
    ctx.fillText('-60 s', left + 2 * dpr, h - 2 * dpr);
    ctx.fillText('now', right - 24 * dpr, h - 2 * dpr);
  }
}
