// The arena map: world frame in metres (x right, y up), drawn on a canvas from the newest snapshot.
export const ROBOT_COLOURS = ['#4aa3ff', '#f0883e', '#3ec46d', '#c678dd', '#e5c07b', '#56b6c2', '#e06c75', '#98c379'];
// A group's colour: its place among the groups on the bus; grey for a robot in no group.
const GROUP_COLOURS = ['#4fc3f7', '#ff8a65', '#aed581', '#ba68c8', '#ffd54f', '#4db6ac', '#f06292', '#90a4ae'];
export const groupColour = (group, groups) =>
  group == null ? '#666666' : GROUP_COLOURS[Math.max(0, groups.indexOf(group)) % GROUP_COLOURS.length];
export const robotColour = (id) => ROBOT_COLOURS[((id % ROBOT_COLOURS.length) + ROBOT_COLOURS.length) % ROBOT_COLOURS.length];

const BODY_RADIUS_M = 0.07;  // a JetBot
const TRAIL_S = 30;

export class ArenaMap {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.snap = null;
    this.trails = new Map();  // id -> [[t_s, x, y], ...]
    this.bounds = null;       // {x0, y0, x1, y1} in metres; grows to show everything, Fit resets it
    this.pathDraft = [];      // waypoints being clicked, not yet sent
    this.view = { scale: 100, ox: 0, oy: 0 };
    new ResizeObserver(() => this.resize()).observe(canvas);
    this.resize();
  }

  resize() {
    const r = this.canvas.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    this.canvas.width = Math.max(1, Math.round(r.width * dpr));
    this.canvas.height = Math.max(1, Math.round(r.height * dpr));
    this.dpr = dpr;
  }

  fit() { this.bounds = null; }

  update(snap) {
    this.snap = snap;
    const now = performance.now() / 1000;
    for (const r of snap.robots) {
      if (!r.pose) continue;
      let t = this.trails.get(r.id);
      if (!t) this.trails.set(r.id, (t = []));
      const last = t[t.length - 1];
      // 2 cm between trail points: the camera noise (5 mm) would otherwise draw a zigzag
      if (!last || Math.hypot(last[1] - r.pose.x_m, last[2] - r.pose.y_m) > 0.02) t.push([now, r.pose.x_m, r.pose.y_m]);
      while (t.length && t[0][0] < now - TRAIL_S) t.shift();
    }
    this.grow(snap);
  }

  // Expands the bounds to everything worth seeing, with a margin; never shrinks by itself (a map
  // that rescales every frame is hard to click on).
  grow(snap) {
    const pts = [];
    // a metre around each robot: room to click a goal beside the swarm
    for (const r of snap.robots) if (r.pose) pts.push([r.pose.x_m, r.pose.y_m, 1.0]);
    for (const o of snap.obstacles) pts.push([o.x_m, o.y_m, o.radius_m + snap.safety_margin_m + 0.2]);
    if (snap.goal) pts.push([snap.goal.x_m, snap.goal.y_m, 0.4]);
    if (snap.path) for (const [x, y] of snap.path.waypoints) pts.push([x, y, 0.3]);
    if (!pts.length) return;
    let b = this.bounds ? { ...this.bounds } : { x0: Infinity, y0: Infinity, x1: -Infinity, y1: -Infinity };
    for (const [x, y, m] of pts) {
      b.x0 = Math.min(b.x0, x - m); b.y0 = Math.min(b.y0, y - m);
      b.x1 = Math.max(b.x1, x + m); b.y1 = Math.max(b.y1, y + m);
    }
    this.bounds = b;
  }

  layout() {
    const w = this.canvas.width, h = this.canvas.height;
    const b = this.bounds || { x0: 0, y0: 0, x1: 4, y1: 3 };
    const pad = 24 * this.dpr;
    const scale = Math.min((w - 2 * pad) / (b.x1 - b.x0), (h - 2 * pad) / (b.y1 - b.y0));
    // Centre the bounds in the canvas.
    this.view = { scale, ox: w / 2 - scale * (b.x0 + b.x1) / 2, oy: h / 2 + scale * (b.y0 + b.y1) / 2 };
  }
  toPx(x, y) { return [this.view.ox + this.view.scale * x, this.view.oy - this.view.scale * y]; }
  toWorld(px, py) { return [(px - this.view.ox) / this.view.scale, (this.view.oy - py) / this.view.scale]; }
  // From a mouse event's client coordinates to metres, and back (the browser test clicks through this).
  clientToWorld(cx, cy) {
    const r = this.canvas.getBoundingClientRect();
    return this.toWorld((cx - r.left) * this.dpr, (cy - r.top) * this.dpr);
  }
  worldToClient(x, y) {
    const r = this.canvas.getBoundingClientRect();
    const [px, py] = this.toPx(x, y);
    return [r.left + px / this.dpr, r.top + py / this.dpr];
  }

  draw() {
    const { ctx } = this;
    const w = this.canvas.width, h = this.canvas.height, dpr = this.dpr;
    this.layout();
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = '#0d1014';
    ctx.fillRect(0, 0, w, h);
    this.drawGrid();
    const snap = this.snap;
    if (!snap) return;
    const s = this.view.scale;

    for (const o of snap.obstacles) {
      const [cx, cy] = this.toPx(o.x_m, o.y_m);
      ctx.beginPath(); ctx.arc(cx, cy, o.radius_m * s, 0, 2 * Math.PI);
      ctx.fillStyle = 'rgba(229,72,77,0.28)'; ctx.fill();
      ctx.strokeStyle = '#e5484d'; ctx.lineWidth = 2 * dpr; ctx.stroke();
      ctx.beginPath(); ctx.arc(cx, cy, (o.radius_m + snap.safety_margin_m) * s, 0, 2 * Math.PI);
      ctx.setLineDash([6 * dpr, 5 * dpr]); ctx.strokeStyle = 'rgba(229,72,77,0.75)'; ctx.lineWidth = 1.5 * dpr;
      ctx.stroke(); ctx.setLineDash([]);
    }

    // The task: path polyline and goal flag.
    if (snap.path && snap.task === 'path') this.polyline(snap.path.waypoints, '#e5c07b', [8, 6]);
    if (snap.goal && snap.task !== 'path') this.goalMark(snap.goal.x_m, snap.goal.y_m);
    if (this.pathDraft.length) this.polyline(this.pathDraft, '#ffffff', [3, 4], true);

    for (const [id, t] of this.trails) {
      if (t.length < 2) continue;
      ctx.beginPath();
      t.forEach(([, x, y], i) => { const [px, py] = this.toPx(x, y); i ? ctx.lineTo(px, py) : ctx.moveTo(px, py); });
      ctx.strokeStyle = robotColour(id) + '99'; ctx.lineWidth = 2 * dpr; ctx.stroke();
    }

    // The formation's set points around the leader: its shape as the robots should hold it now.
    const f = snap.formation;
    const byId = new Map(snap.robots.filter((r) => r.pose).map((r) => [r.id, r]));
    if (f && f.setpoints.length && byId.has(f.leader_id)) {
      const all = new Map([[f.leader_id, byId.get(f.leader_id).pose]]);
      for (const p of f.setpoints) all.set(p.id, p);
      ctx.setLineDash([4 * dpr, 4 * dpr]); ctx.strokeStyle = 'rgba(255,255,255,0.55)'; ctx.lineWidth = 1.2 * dpr;
      for (const p of f.setpoints) for (const l of p.leaders) {
        const a = all.get(l); if (!a) continue;
        const [ax, ay] = this.toPx(a.x_m, a.y_m), [bx, by] = this.toPx(p.x_m, p.y_m);
        ctx.beginPath(); ctx.moveTo(ax, ay); ctx.lineTo(bx, by); ctx.stroke();
      }
      for (const p of f.setpoints) {
        const [px, py] = this.toPx(p.x_m, p.y_m);
        ctx.beginPath(); ctx.arc(px, py, Math.max(BODY_RADIUS_M * s, 5 * dpr), 0, 2 * Math.PI);
        ctx.strokeStyle = robotColour(p.id); ctx.stroke();
      }
      ctx.setLineDash([]);
    }

    for (const r of snap.robots) if (r.pose) this.robot(r, f && f.leader_id === r.id);
  }

  drawGrid() {
    const { ctx } = this;
    const w = this.canvas.width, h = this.canvas.height, dpr = this.dpr;
    const [x0, y1] = this.toWorld(0, 0), [x1, y0] = this.toWorld(w, h);
    const span = Math.max(x1 - x0, y1 - y0);
    const step = span > 20 ? 5 : span > 8 ? 1 : span > 3 ? 0.5 : 0.25;
    ctx.lineWidth = 1;
    ctx.font = `${11 * dpr}px system-ui, sans-serif`;
    ctx.fillStyle = '#6b7683';
    for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) {
      const [px] = this.toPx(x, 0);
      ctx.strokeStyle = Math.abs(x % 1) < 1e-6 ? '#29313b' : '#1c222a';
      ctx.beginPath(); ctx.moveTo(px, 0); ctx.lineTo(px, h); ctx.stroke();
      ctx.fillText(`${+x.toFixed(2)} m`, px + 3 * dpr, h - 5 * dpr);
    }
    for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) {
      const [, py] = this.toPx(0, y);
      ctx.strokeStyle = Math.abs(y % 1) < 1e-6 ? '#29313b' : '#1c222a';
      ctx.beginPath(); ctx.moveTo(0, py); ctx.lineTo(w, py); ctx.stroke();
      ctx.fillText(`${+y.toFixed(2)}`, 4 * dpr, py - 3 * dpr);
    }
  }

  polyline(points, colour, dash, markers = false) {
    const { ctx, dpr } = this;
    ctx.beginPath();
    points.forEach(([x, y], i) => { const [px, py] = this.toPx(x, y); i ? ctx.lineTo(px, py) : ctx.moveTo(px, py); });
    ctx.setLineDash(dash.map((d) => d * dpr)); ctx.strokeStyle = colour; ctx.lineWidth = 2 * dpr; ctx.stroke();
    ctx.setLineDash([]);
    if (markers || points.length === 1)
      for (const [x, y] of points) {
        const [px, py] = this.toPx(x, y);
        ctx.beginPath(); ctx.arc(px, py, 3.5 * dpr, 0, 2 * Math.PI); ctx.fillStyle = colour; ctx.fill();
      }
  }

  goalMark(x, y) {
    const { ctx, dpr } = this;
    const [px, py] = this.toPx(x, y);
    ctx.strokeStyle = '#ffd400'; ctx.lineWidth = 2.5 * dpr;
    const r = 9 * dpr;
    ctx.beginPath(); ctx.arc(px, py, r, 0, 2 * Math.PI); ctx.stroke();
    ctx.beginPath(); ctx.moveTo(px - r * 1.6, py); ctx.lineTo(px + r * 1.6, py);
    ctx.moveTo(px, py - r * 1.6); ctx.lineTo(px, py + r * 1.6); ctx.stroke();
    ctx.fillStyle = '#ffd400'; ctx.font = `600 ${12 * dpr}px system-ui, sans-serif`;
    ctx.fillText('goal', px + r + 4 * dpr, py - r);
  }

  robot(r, isLeader) {
    const { ctx, dpr } = this;
    const s = this.view.scale;
    const [px, py] = this.toPx(r.pose.x_m, r.pose.y_m);
    const rad = Math.max(BODY_RADIUS_M * s, 7 * dpr);
    const h = r.pose.heading_rad;
    // With two or more groups on the bus, each group's robots in one colour; else each robot its own.
    const groups = this.groups || [];
    const colour = groups.length > 1 ? groupColour(r.group, groups) : robotColour(r.id);
    const faded = r.lost || r.link === 'lost' || r.link === 'none';
    ctx.globalAlpha = faded ? 0.45 : 1;
    if (isLeader) {  // the leader: a ring around it
      ctx.beginPath(); ctx.arc(px, py, rad + 5 * dpr, 0, 2 * Math.PI);
      ctx.strokeStyle = '#ffd400'; ctx.lineWidth = 2.5 * dpr; ctx.stroke();
    }
    ctx.beginPath(); ctx.arc(px, py, rad, 0, 2 * Math.PI);
    ctx.fillStyle = colour; ctx.fill();
    ctx.strokeStyle = r.mode === 'estop' ? '#ff3b3b' : '#0d1014'; ctx.lineWidth = 2 * dpr; ctx.stroke();
    // Heading: a line from the centre to beyond the body (screen y is down).
    ctx.beginPath(); ctx.moveTo(px, py);
    ctx.lineTo(px + Math.cos(h) * rad * 1.8, py - Math.sin(h) * rad * 1.8);
    ctx.strokeStyle = '#ffffff'; ctx.lineWidth = 2.5 * dpr; ctx.stroke();
    ctx.fillStyle = '#ffffff'; ctx.font = `700 ${13 * dpr}px system-ui, sans-serif`;
    const label = isLeader ? `${r.id} L` : `${r.id}`;
    ctx.fillText(label, px + rad + 4 * dpr, py + rad + 12 * dpr);
    ctx.globalAlpha = 1;
  }
}
