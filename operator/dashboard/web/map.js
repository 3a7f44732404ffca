// The arena map: world frame in metres (x right, y up), drawn on a canvas from the newest snapshot.
export const ROBOT_COLOURS = ['#4aa3ff', '#f0883e', '#3ec46d', '#c678dd', '#e5c07b', '#56b6c2', '#e06c75', '#98c379'];
// A group's colour: its place among the groups on the bus; grey for a robot in no group.
const GROUP_COLOURS = ['#4fc3f7', '#ff8a65', '#aed581', '#ba68c8', '#ffd54f', '#4db6ac', '#f06292', '#90a4ae'];
export const groupColour = (group, groups) =>
  group == null ? '#666666' : GROUP_COLOURS[Math.max(0, groups.indexOf(group)) % GROUP_COLOURS.length];
export const robotColour = (id) => ROBOT_COLOURS[((id % ROBOT_COLOURS.length) + ROBOT_COLOURS.length) % ROBOT_COLOURS.length];
// The one colour a robot has on the page, map and table alike: its group's when two or more groups are
// on the bus (`groups`: their names, sorted), else its own by id.
export const robotColourIn = (id, group, groups) => (groups.length > 1 ? groupColour(group, groups) : robotColour(id));
// The ring around the selected (clicked or searched) robot: a colour no robot, group or mark has.
export const HALO_COLOUR = '#ff3df2';

const BODY_RADIUS_M = 0.07;  // a JetBot
export const groupLabel = (g) => (g == null ? 'none' : g === '' ? 'default' : g);
// Each group's formation and task from a snapshot (a server before groups sent only the newest).
export const formations = (snap) => snap.formations || (snap.formation ? [snap.formation] : []);
export const tasks = (snap) => snap.tasks || (snap.goal || snap.path ? [{ group: '', task: snap.task, goal: snap.goal, path: snap.path }] : []);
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
    this.manual = null;       // the operator's zoom and pan ({scale, ox, oy}); null: fitted to the bounds
    this.group = null;        // the selected group (its formation drawn brighter)
    this.drag = null;         // {x, y, moved} while a button is down on the map
    this.selected = null;     // the robot id clicked or searched for: ringed, its id always written
    this.labelled = [];       // the ids written in the last draw, with their boxes (canvas px): for the tests
    new ResizeObserver(() => this.resize()).observe(canvas);
    this.resize();
    // Wheel: zoom about the cursor (the point under it stays put). Drag: pan; a drag is not a click.
    canvas.addEventListener('wheel', (e) => {
      e.preventDefault();
      this.zoomAt(e.clientX, e.clientY, Math.exp(-Math.max(-500, Math.min(500, e.deltaY)) * 0.0015));
    }, { passive: false });
    canvas.addEventListener('mousedown', (e) => { if (e.button === 0) this.drag = { x: e.clientX, y: e.clientY, moved: false }; });
    window.addEventListener('mousemove', (e) => {
      const d = this.drag;
      if (!d || !(e.buttons & 1)) return;
      if (!d.moved && Math.hypot(e.clientX - d.x, e.clientY - d.y) < 4) return;  // a shaky click is a click
      if (!d.moved) canvas.classList.add('panning');
      d.moved = true;
      this.panBy((e.clientX - d.x) * this.dpr, (e.clientY - d.y) * this.dpr);
      d.x = e.clientX; d.y = e.clientY;
    });
    // The click that ends a drag follows its mouseup at once: it is swallowed (see wasDrag).
    window.addEventListener('mouseup', () => {
      if (this.drag && this.drag.moved) this.dragEndedAt = performance.now();
      this.drag = null;
      canvas.classList.remove('panning');
    });
  }

  // True for the click that ends a drag (the page must not send a goal for it).
  wasDrag() { return this.dragEndedAt != null && performance.now() - this.dragEndedAt < 100; }
  zoomAt(clientX, clientY, factor) {
    const r = this.canvas.getBoundingClientRect();
    const px = (clientX - r.left) * this.dpr, py = (clientY - r.top) * this.dpr;
    const v = this.manual || this.view;
    const scale = Math.max(2, Math.min(5000, v.scale * factor));  // 2 px/m .. 5 px/mm
    const [wx, wy] = [(px - v.ox) / v.scale, (v.oy - py) / v.scale];
    this.manual = { scale, ox: px - scale * wx, oy: py + scale * wy };
    this.view = { ...this.manual };
  }
  panBy(dx, dy) {
    const v = this.manual || this.view;
    this.manual = { scale: v.scale, ox: v.ox + dx, oy: v.oy + dy };
    this.view = { ...this.manual };
  }

  resize() {
    const r = this.canvas.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    this.canvas.width = Math.max(1, Math.round(r.width * dpr));
    this.canvas.height = Math.max(1, Math.round(r.height * dpr));
    this.dpr = dpr;
    // Setting the size clears the canvas, and the observer runs after this frame's draw: draw now, or
    // the map stays blank until the next animation frame (none in a hidden window).
    this.draw();
  }

  // Fit: the operator's zoom and pan dropped, the bounds shrunk to what is there now.
  fit() { this.bounds = null; this.manual = null; if (this.snap) this.grow(this.snap); this.layout(); }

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
    for (const t of tasks(snap)) {
      if (t.goal) pts.push([t.goal.x_m, t.goal.y_m, 0.4]);
      if (t.path) for (const [x, y] of t.path.waypoints) pts.push([x, y, 0.3]);
    }
    if (!pts.length) return;
    let b = this.bounds ? { ...this.bounds } : { x0: Infinity, y0: Infinity, x1: -Infinity, y1: -Infinity };
    for (const [x, y, m] of pts) {
      b.x0 = Math.min(b.x0, x - m); b.y0 = Math.min(b.y0, y - m);
      b.x1 = Math.max(b.x1, x + m); b.y1 = Math.max(b.y1, y + m);
    }
    this.bounds = b;
  }

  layout() {
    if (this.manual) { this.view = { ...this.manual }; return; }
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

    // Each group's task: path polyline or goal flag.
    const named = tasks(snap).length > 1;
    for (const t of tasks(snap)) {
      if (t.path && t.task === 'path') this.polyline(t.path.waypoints, '#e5c07b', [8, 6]);
      if (t.goal && t.task !== 'path') this.goalMark(t.goal.x_m, t.goal.y_m, named ? `goal ${groupLabel(t.group)}` : 'goal');
    }
    if (this.pathDraft.length) this.polyline(this.pathDraft, '#ffffff', [3, 4], true);

    // Drawn in batches, one path per colour: 100 robots are a handful of strokes, not hundreds.
    const groups = this.groups || [];
    const colourOf = (id, group) => robotColourIn(id, group, groups);
    const groupOf = new Map(snap.robots.map((r) => [r.id, r.group]));
    const trails = new Map();  // colour -> [trail]
    for (const [id, t] of this.trails) {
      if (t.length < 2) continue;
      const c = colourOf(id, groupOf.get(id));
      if (!trails.has(c)) trails.set(c, []);
      trails.get(c).push(t);
    }
    ctx.lineWidth = 2 * dpr;
    for (const [c, list] of trails) {
      ctx.beginPath();
      for (const t of list) t.forEach(([, x, y], i) => { const [px, py] = this.toPx(x, y); i ? ctx.lineTo(px, py) : ctx.moveTo(px, py); });
      ctx.strokeStyle = c + '99'; ctx.stroke();
    }

    // Every group's formation: its set points around its leader (the selected group's brighter).
    const byId = new Map(snap.robots.filter((r) => r.pose).map((r) => [r.id, r]));
    const leaders = new Set();
    for (const f of formations(snap)) {
      if (!byId.has(f.leader_id)) continue;
      leaders.add(f.leader_id);
      if (!f.setpoints.length) continue;
      const selected = this.group == null || f.group === this.group || formations(snap).length === 1;
      const all = new Map([[f.leader_id, byId.get(f.leader_id).pose]]);
      for (const p of f.setpoints) all.set(p.id, p);
      ctx.setLineDash([4 * dpr, 4 * dpr]); ctx.lineWidth = 1.2 * dpr;
      ctx.strokeStyle = selected ? 'rgba(255,255,255,0.55)' : 'rgba(255,255,255,0.25)';
      ctx.beginPath();
      for (const p of f.setpoints) for (const l of p.leaders) {
        const a = all.get(l); if (!a) continue;
        const [ax, ay] = this.toPx(a.x_m, a.y_m), [bx, by] = this.toPx(p.x_m, p.y_m);
        ctx.moveTo(ax, ay); ctx.lineTo(bx, by);
      }
      ctx.stroke();
      const rad = Math.max(BODY_RADIUS_M * s, 5 * dpr);
      const rings = new Map();  // colour -> set points
      for (const p of f.setpoints) {
        const c = robotColourIn(p.id, f.group, groups);
        if (!rings.has(c)) rings.set(c, []);
        rings.get(c).push(p);
      }
      ctx.globalAlpha = selected ? 1 : 0.5;
      for (const [c, list] of rings) {
        ctx.beginPath();
        for (const p of list) { const [px, py] = this.toPx(p.x_m, p.y_m); ctx.moveTo(px + rad, py); ctx.arc(px, py, rad, 0, 2 * Math.PI); }
        ctx.strokeStyle = c; ctx.stroke();
      }
      ctx.globalAlpha = 1;
      ctx.setLineDash([]);
    }

    this.robots(snap.robots.filter((r) => r.pose), leaders, colourOf);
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

  goalMark(x, y, label = 'goal') {
    const { ctx, dpr } = this;
    const [px, py] = this.toPx(x, y);
    ctx.strokeStyle = '#ffd400'; ctx.lineWidth = 2.5 * dpr;
    const r = 9 * dpr;
    ctx.beginPath(); ctx.arc(px, py, r, 0, 2 * Math.PI); ctx.stroke();
    ctx.beginPath(); ctx.moveTo(px - r * 1.6, py); ctx.lineTo(px + r * 1.6, py);
    ctx.moveTo(px, py - r * 1.6); ctx.lineTo(px, py + r * 1.6); ctx.stroke();
    ctx.fillStyle = '#ffd400'; ctx.font = `600 ${12 * dpr}px system-ui, sans-serif`;
    ctx.fillText(label, px + r + 4 * dpr, py - r);
  }

  robots(list, leaders, colourOf) {
    const { ctx, dpr } = this;
    const s = this.view.scale;
    const rad = Math.max(BODY_RADIUS_M * s, 7 * dpr);
    const w = this.canvas.width, h = this.canvas.height, m = rad * 3;
    const onScreen = list.filter((r) => {
      const [px, py] = this.toPx(r.pose.x_m, r.pose.y_m);
      return px > -m && px < w + m && py > -m && py < h + m;
    });
    // Faded: lost by the camera or no state; drawn first, at 45 %.
    const faded = (r) => r.lost || r.link === 'lost' || r.link === 'none';
    for (const pass of [true, false]) {
      const robots = onScreen.filter((r) => faded(r) === pass);
      if (!robots.length) continue;
      ctx.globalAlpha = pass ? 0.45 : 1;
      const ringed = robots.filter((r) => leaders.has(r.id));
      if (ringed.length) {  // the leaders: a ring around each
        ctx.beginPath();
        for (const r of ringed) { const [px, py] = this.toPx(r.pose.x_m, r.pose.y_m); ctx.moveTo(px + rad + 5 * dpr, py); ctx.arc(px, py, rad + 5 * dpr, 0, 2 * Math.PI); }
        ctx.strokeStyle = '#ffd400'; ctx.lineWidth = 2.5 * dpr; ctx.stroke();
      }
      const fills = new Map();  // colour -> robots
      for (const r of robots) {
        const c = colourOf(r.id, r.group);
        if (!fills.has(c)) fills.set(c, []);
        fills.get(c).push(r);
      }
      for (const [c, rs] of fills) {
        ctx.beginPath();
        for (const r of rs) { const [px, py] = this.toPx(r.pose.x_m, r.pose.y_m); ctx.moveTo(px + rad, py); ctx.arc(px, py, rad, 0, 2 * Math.PI); }
        ctx.fillStyle = c; ctx.fill();
      }
      for (const estop of [false, true]) {  // the outline: red in e-stop
        const rs = robots.filter((r) => (r.mode === 'estop') === estop);
        if (!rs.length) continue;
        ctx.beginPath();
        for (const r of rs) { const [px, py] = this.toPx(r.pose.x_m, r.pose.y_m); ctx.moveTo(px + rad, py); ctx.arc(px, py, rad, 0, 2 * Math.PI); }
        ctx.strokeStyle = estop ? '#ff3b3b' : '#0d1014'; ctx.lineWidth = 2 * dpr; ctx.stroke();
      }
      // Heading: a line from the centre to beyond the body (screen y is down).
      ctx.beginPath();
      for (const r of robots) {
        const [px, py] = this.toPx(r.pose.x_m, r.pose.y_m), hd = r.pose.heading_rad;
        ctx.moveTo(px, py); ctx.lineTo(px + Math.cos(hd) * rad * 1.8, py - Math.sin(hd) * rad * 1.8);
      }
      ctx.strokeStyle = '#ffffff'; ctx.lineWidth = 2.5 * dpr; ctx.stroke();
    }
    ctx.globalAlpha = 1;
    const selected = onScreen.find((r) => r.id === this.selected);
    if (selected) this.halo(selected, rad);
    this.labels(onScreen, leaders, rad);
  }

  // The selected robot's ring: two circles in a colour nothing else has, over its neighbours.
  halo(r, rad) {
    const { ctx, dpr } = this;
    const [px, py] = this.toPx(r.pose.x_m, r.pose.y_m);
    ctx.beginPath(); ctx.arc(px, py, rad + 9 * dpr, 0, 2 * Math.PI);
    ctx.strokeStyle = HALO_COLOUR; ctx.lineWidth = 3.5 * dpr; ctx.stroke();
    ctx.beginPath(); ctx.arc(px, py, rad + 15 * dpr, 0, 2 * Math.PI);
    ctx.globalAlpha = 0.6; ctx.lineWidth = 1.5 * dpr; ctx.stroke(); ctx.globalAlpha = 1;
  }
  // Where the halo is (canvas px), for the tests: null when the selected robot is not drawn.
  haloOf() {
    const r = this.snap && this.snap.robots.find((x) => x.id === this.selected && x.pose);
    if (!r) return null;
    const [px, py] = this.toPx(r.pose.x_m, r.pose.y_m);
    return { x: px, y: py, r: Math.max(BODY_RADIUS_M * this.view.scale, 7 * this.dpr) + 9 * this.dpr };
  }

  // Ids where they fit on screen, whatever the number of robots: each label takes the first of four
  // places beside its robot that overlaps no label written and no other robot's body; the selected
  // robot first (written in any case), then the leaders, then by id. Zoomed out, a crowd gets some
  // labels; zoomed in far enough, every robot its own.
  labels(robots, leaders, rad) {
    const { ctx, dpr } = this;
    const px = new Map(robots.map((r) => [r.id, this.toPx(r.pose.x_m, r.pose.y_m)]));
    const size = 12 * dpr, pad = 2 * dpr;
    ctx.font = `700 ${size}px system-ui, sans-serif`;
    const rank = (r) => (r.id === this.selected ? 0 : leaders.has(r.id) ? 1 : 2);
    const order = [...robots].sort((a, b) => rank(a) - rank(b) || a.id - b.id);
    // The bodies, on a grid of cells (a label is checked against the robots near it only).
    const cell = Math.max(32 * dpr, 4 * rad);
    const grid = new Map();
    const key = (i, j) => i * 100003 + j;  // a number, not a string: no allocation per look-up
    const cellKey = (x, y) => key(Math.floor(x / cell), Math.floor(y / cell));
    for (const r of robots) {
      const [x, y] = px.get(r.id), k = cellKey(x, y);
      if (!grid.has(k)) grid.set(k, []);
      grid.get(k).push([r.id, x, y]);
    }
    const placed = [];
    const overlaps = (b, id) => {
      for (const p of placed) if (b.x0 < p.x1 && p.x0 < b.x1 && b.y0 < p.y1 && p.y0 < b.y1) return true;
      const cx0 = Math.floor(b.x0 / cell) - 1, cx1 = Math.floor(b.x1 / cell) + 1;
      const cy0 = Math.floor(b.y0 / cell) - 1, cy1 = Math.floor(b.y1 / cell) + 1;
      for (let i = cx0; i <= cx1; ++i) for (let j = cy0; j <= cy1; ++j)
        for (const [other, x, y] of grid.get(key(i, j)) || [])
          if (other !== id && b.x0 < x + rad && x - rad < b.x1 && b.y0 < y + rad && y - rad < b.y1) return true;
      return false;
    };
    this.labelled = [];
    for (const r of order) {
      const [x, y] = px.get(r.id);
      const text = leaders.has(r.id) ? `${r.id} L` : `${r.id}`;
      if (this.labelFont !== ctx.font) { this.labelFont = ctx.font; this.labelWidths = new Map(); }
      if (!this.labelWidths.has(text)) this.labelWidths.set(text, ctx.measureText(text).width);  // once per text
      const w = this.labelWidths.get(text) + 2 * pad, h = size + 2 * pad;
      const d = rad * 0.75 + 2 * dpr;  // beside the body's corner, clear of its outline
      const spots = [[x + d, y + d], [x + d, y - d - h], [x - d - w, y + d], [x - d - w, y - d - h]];
      let box = null;
      for (const [x0, y0] of spots) {
        const b = { x0, y0, x1: x0 + w, y1: y0 + h };
        if (!overlaps(b, r.id)) { box = b; break; }
      }
      if (!box && r.id === this.selected) box = { x0: spots[0][0], y0: spots[0][1], x1: spots[0][0] + w, y1: spots[0][1] + h };
      if (!box) continue;
      placed.push(box);
      this.labelled.push({ id: r.id, text, selected: r.id === this.selected, ...box });
    }
    // Drawn in batches: the plates in one path, then the texts (the selected one's in the halo's colour).
    ctx.beginPath();
    for (const b of this.labelled) if (!b.selected) ctx.rect(b.x0, b.y0, b.x1 - b.x0, b.y1 - b.y0);
    ctx.fillStyle = 'rgba(13,16,20,0.7)'; ctx.fill();
    ctx.fillStyle = '#ffffff';
    for (const b of this.labelled) if (!b.selected) ctx.fillText(b.text, b.x0 + pad, b.y1 - pad - 0.15 * size);
    for (const b of this.labelled) {
      if (!b.selected) continue;
      ctx.fillStyle = HALO_COLOUR; ctx.fillRect(b.x0, b.y0, b.x1 - b.x0, b.y1 - b.y0);
      ctx.fillStyle = '#000000'; ctx.fillText(b.text, b.x0 + pad, b.y1 - pad - 0.15 * size);
    }
  }

  // The robot drawn nearest the client point, within `slack_px` (CSS px) of its body; null if none.
  robotAt(clientX, clientY, slack_px = 6) {
    if (!this.snap) return null;
    const r0 = this.canvas.getBoundingClientRect();
    const x = (clientX - r0.left) * this.dpr, y = (clientY - r0.top) * this.dpr;
    const reach = Math.max(BODY_RADIUS_M * this.view.scale, 7 * this.dpr) + slack_px * this.dpr;
    let best = null, bestD = Infinity;
    for (const r of this.snap.robots) {
      if (!r.pose) continue;
      const [px, py] = this.toPx(r.pose.x_m, r.pose.y_m);
      const d = Math.hypot(px - x, py - y);
      if (d <= reach && d < bestD) { best = r; bestD = d; }
    }
    return best;
  }

  // Brings robot `id` into view: centred when it is off screen (or at the edge), and zoomed in until
  // its nearest neighbour is 48 CSS px away (room for both ids); the view is then the operator's (Fit undoes it).
  showRobot(id) {
    const r = this.snap && this.snap.robots.find((x) => x.id === id && x.pose);
    if (!r) return false;
    this.layout();
    const v = this.view, dpr = this.dpr;
    let nearest = Infinity;
    for (const o of this.snap.robots)
      if (o.pose && o.id !== id) nearest = Math.min(nearest, Math.hypot(o.pose.x_m - r.pose.x_m, o.pose.y_m - r.pose.y_m));
    const want = isFinite(nearest) && nearest > 1e-3 ? (48 * dpr) / nearest : v.scale;
    const scale = Math.max(2, Math.min(5000, Math.max(v.scale, want)));
    const [px, py] = this.toPx(r.pose.x_m, r.pose.y_m);
    const m = 40 * dpr, w = this.canvas.width, h = this.canvas.height;
    const off = px < m || px > w - m || py < m || py > h - m;
    if (!off && scale === v.scale) return true;
    // Zoomed about the robot (it stays where it is) when on screen, else centred.
    const [cx, cy] = off ? [w / 2, h / 2] : [px, py];
    this.manual = { scale, ox: cx - scale * r.pose.x_m, oy: cy + scale * r.pose.y_m };
    this.view = { ...this.manual };
    return true;
  }
}
