// The robots table at swarm scale: a row per group (count, worst fault; click to expand or collapse)
// over its robots' rows, faulted and stale first. Rows are made once per robot and updated in place,
// cell by cell, only where the text changed: 100 robots at 30 Hz are no 100 rows rebuilt per frame.
import { robotColourIn, groupColour, groupLabel, formations } from './map.js';

const COLUMNS = 10;
const fmt = (v, digits = 2) => (v == null || !isFinite(v) ? '—' : v.toFixed(digits));
const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[c]);
const age = (s) => (s == null || !isFinite(s) || s > 1e6 ? 'never' : s < 1 ? `${(s * 1000).toFixed(0)} ms` : `${s.toFixed(1)} s`);

// How bad a robot looks, most first: [rank, label]. 0 is fine.
export function fault(r) {
  if (r.link === 'lost') return [6, 'link lost'];
  if (r.link === 'none') return [5, 'no state'];
  if (r.mode === 'unreachable' || r.mode === 'stale') return [4, r.mode];
  if (r.link === 'stale') return [3, 'link stale'];
  if (r.lost) return [3, 'camera lost'];
  if (r.last_error) return [2, 'error'];
  if (r.mode === 'estop') return [1, 'e-stop'];
  if (r.mode === 'external_waiting') return [1, 'no command'];  // its script's steps stopped: it stands
  return [0, 'ok'];
}

const groupKey = (g) => (g == null ? 'none' : `g:${g}`);

// The external task (a user's own controller): how old the robot's newest velocity step is.
function commandAge(r) {
  if (r.command_age_s === null || r.command_age_s === undefined) return '';
  const late = r.command_age_s > 0.2;
  return ` <span class="${late ? 'muted warn' : 'muted'}" title="age of its newest cmd/velocity step">cmd ${fmt(r.command_age_s, 2)} s</span>`;
}

export class RobotTable {
  constructor(tbody) {
    this.tbody = tbody;
    this.rows = new Map();       // robot id -> {tr, cells, html}
    this.groupRows = new Map();  // group key -> {tr, html}
    this.expanded = new Map();   // group key -> bool (the operator's choice)
    this.order = '';
    this.empty = null;
    this.last = null;
    this.selected = null;        // the robot found or clicked: its row highlighted, its group open
    this.onSelect = null;        // called with a robot's id when its row is clicked
    tbody.addEventListener('click', (e) => {
      const robot = e.target.closest('tr[data-robot-id]');
      if (robot && this.onSelect) { this.onSelect(+robot.dataset.robotId); return; }
      const tr = e.target.closest('tr[data-group-row]');
      if (!tr) return;
      const key = tr.dataset.groupRow;
      this.expanded.set(key, !this.isExpanded(key));
      if (this.last) this.update(...this.last);
    });
  }

  // Robot `id` selected: its group opened, its row highlighted and scrolled into view (null: none).
  select(id) {
    const prev = this.rows.get(this.selected);
    if (prev) prev.tr.classList.remove('selected');
    this.selected = id;
    const row = this.rows.get(id);
    if (!row || !this.last) return false;
    this.expanded.set(groupKey(this.last[0].robots.find((r) => r.id === id)?.group ?? null), true);
    this.update(...this.last);
    row.tr.classList.add('selected');
    row.tr.scrollIntoView({ block: 'nearest' });
    return true;
  }

  // Few robots: every group open; many: collapsed until clicked.
  isExpanded(key) { return this.expanded.get(key) ?? (this.last ? this.last[0].robots.length : 0) <= 12; }

  update(s, groups) {
    this.last = [s, groups];
    const leaders = new Set(formations(s).map((f) => f.leader_id));
    const seen = new Set();
    const byGroup = new Map();  // key -> {group, robots: [[rank, label, r]]}
    for (const r of s.robots) {
      seen.add(r.id);
      const key = groupKey(r.group);
      if (!byGroup.has(key)) byGroup.set(key, { group: r.group, robots: [] });
      byGroup.get(key).robots.push([...fault(r), r]);
    }
    for (const [id, row] of this.rows) if (!seen.has(id)) { row.tr.remove(); this.rows.delete(id); }
    for (const [key, row] of this.groupRows) if (!byGroup.has(key)) { row.tr.remove(); this.groupRows.delete(key); }

    const sorted = [...byGroup.entries()].map(([key, g]) => {
      g.robots.sort((a, b) => b[0] - a[0] || a[2].id - b[2].id);
      return [key, g];
    }).sort(([ka, a], [kb, b]) => b.robots[0][0] - a.robots[0][0] || (ka < kb ? -1 : ka > kb ? 1 : 0));

    const order = [];
    for (const [key, g] of sorted) {
      const open = this.isExpanded(key);
      order.push(this.groupRow(key, g, groups, open));
      for (const [rank, label, r] of g.robots) order.push(this.robotRow(r, rank, label, groups, leaders.has(r.id), open));
    }
    if (!s.robots.length) {
      if (!this.empty) {
        this.empty = document.createElement('tr');
        this.empty.innerHTML = `<td colspan="${COLUMNS}" class="muted">no robot heard yet</td>`;
      }
      order.push(this.empty);
    } else if (this.empty) { this.empty.remove(); this.empty = null; }
    // Moved only when the order changed (a fault appeared or cleared), never rebuilt.
    const key = order.map((tr) => tr.dataset.robotId ?? tr.dataset.groupRow ?? '-').join(',');
    if (key !== this.order) {
      const frag = document.createDocumentFragment();
      for (const tr of order) frag.appendChild(tr);
      this.tbody.appendChild(frag);
      this.order = key;
    }
  }

  groupRow(key, g, groups, open) {
    let row = this.groupRows.get(key);
    if (!row) {
      const tr = document.createElement('tr');
      tr.className = 'group-row';
      tr.dataset.groupRow = key;
      this.groupRows.set(key, (row = { tr, html: '' }));
    }
    const [rank, label] = g.robots[0];
    const bad = g.robots.filter((x) => x[0] > 0).length;
    row.tr.dataset.count = g.robots.length;
    row.tr.dataset.worst = label;
    row.tr.dataset.expanded = open;
    const cls = rank >= 4 ? 'bad' : rank >= 2 ? 'warn' : 'ok';
    const html = `<td colspan="${COLUMNS}"><span class="caret">${open ? '▾' : '▸'}</span>
      <span class="dot" style="background:${groupColour(g.group, groups)}"></span><b>${esc(groupLabel(g.group))}</b>
      · ${g.robots.length} robot${g.robots.length === 1 ? '' : 's'} · worst: <span class="badge ${cls}">${esc(label)}</span>
      ${bad ? `<span class="muted">${bad} not ok</span>` : ''}</td>`;
    if (html !== row.html) { row.tr.innerHTML = html; row.html = html; }
    return row.tr;
  }

  robotRow(r, rank, label, groups, isLeader, open) {
    let row = this.rows.get(r.id);
    if (!row) {
      const tr = document.createElement('tr');
      tr.dataset.robotId = r.id;
      const cells = [];
      for (let i = 0; i < COLUMNS; ++i) cells.push(tr.appendChild(document.createElement('td')));
      cells[COLUMNS - 1].className = 'err';
      this.rows.set(r.id, (row = { tr, cells, html: new Array(COLUMNS).fill(null) }));
    }
    const p = r.pose;
    const d = row.tr.dataset;
    // What the tests read: always current, even collapsed.
    d.mode = r.mode || ''; d.x = p ? p.x_m : ''; d.y = p ? p.y_m : ''; d.group = r.group ?? ''; d.fault = label;
    if (row.tr.hidden === open) row.tr.hidden = !open;
    if (!open) return row.tr;  // its cells are brought up to date when it is shown
    const link = r.link === 'ok' ? 'ok' : r.link === 'stale' ? 'warn' : 'bad';
    const html = [
      `<span class="dot" style="background:${robotColourIn(r.id, r.group, groups)}"></span>${r.id}${isLeader ? ' <b title="leader">L</b>' : ''}`,
      `<span class="dot" style="background:${groupColour(r.group, groups)}"></span>${esc(groupLabel(r.group))}`,
      `<span class="mode ${esc(r.mode || '')}">${esc(r.mode || '—')}</span>${commandAge(r)}`,
      `${p ? `${fmt(p.x_m)}, ${fmt(p.y_m)}` : '—'}${r.lost ? ' <span class="muted">(lost)</span>' : ''}`,
      p ? `${fmt((p.heading_rad * 180) / Math.PI, 0)}°` : '—',
      fmt(r.v_mps, 3),
      age(r.pose_age_s),
      `<span class="badge ${link}">${esc(r.link)}${r.state_age_s != null ? ` ${age(r.state_age_s)}` : ''}</span>`,
      r.battery_v == null ? '<span class="muted">no monitor</span>' : `${fmt(r.battery_v, 2)} V`,
      esc(r.last_error || ''),
    ];
    for (let i = 0; i < COLUMNS; ++i)
      if (html[i] !== row.html[i]) { row.cells[i].innerHTML = html[i]; row.html[i] = html[i]; }
    row.tr.classList.toggle('faulted', rank >= 2);
    return row.tr;
  }
}
