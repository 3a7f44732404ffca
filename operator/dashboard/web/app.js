// The dashboard page: one live event stream in, the operator's commands out (fetch, JSON). The map
// and plots redraw on animation frames from the newest snapshot. The stream is coalesced by the
// server, and again here: a page behind (a busy or loaded machine) takes only the newest snapshot
// that arrived, and the e-stop's word comes in an event of its own, shown the moment it arrives.
import { ArenaMap, groupLabel, formations, tasks } from './map.js';
import { DistancePlots } from './plots.js';
import { RobotTable } from './table.js';

const $ = (id) => document.getElementById(id);
const map = new ArenaMap($('map'));
const plots = new DistancePlots($('plots'));
const table = new RobotTable($('robots').tBodies[0]);
// The page's own cost, for the browser test and the console: each drawn frame (map and plots) and
// each stream message (parse, table, cards), as [start, ms]; summary(sinceMs) gives percentiles.
const perf = {
  draws: [], messages: [],
  received: 0, handled: 0,  // snapshots that arrived, and those taken in (the rest: skipped, older)
  skips: [],                // per snapshot taken in: how many older ones it replaced
  estops: [],               // each e-stop word shown: {at (Date.now()), via ('event'|'snapshot'), version, engaged, handled}
  note(list, t0) { list.push([t0, performance.now() - t0]); if (list.length > 4000) list.splice(0, 2000); },
  summary(since = 0) {
    const stats = (list) => {
      const xs = list.filter(([t]) => t >= since);
      const ms = xs.map(([, d]) => d).sort((a, b) => a - b);
      const q = (f) => (ms.length ? ms[Math.min(ms.length - 1, Math.floor(f * ms.length))] : null);
      const span = xs.length > 1 ? (xs[xs.length - 1][0] - xs[0][0]) / 1000 : 0;
      return { n: ms.length, p50_ms: q(0.5), p99_ms: q(0.99), max_ms: ms.length ? ms[ms.length - 1] : null,
        rate_hz: span > 0 ? (xs.length - 1) / span : null };
    };
    return { draw: stats(this.draws), message: stats(this.messages) };
  },
};
let snap = null;
let config = { token_required: true, watch_protected: false, presets: [], max_speed_mps: 1 };
let lastMessageAt = 0;

// ---- the token: typed once, kept in this browser (localStorage), or given as #token=... ----------
const tokenInput = $('token');
const fromHash = new URLSearchParams(location.hash.slice(1)).get('token');
if (fromHash) { localStorage.setItem('jetswarm.token', fromHash); history.replaceState(null, '', location.pathname); }
tokenInput.value = localStorage.getItem('jetswarm.token') || '';
tokenInput.addEventListener('change', () => { localStorage.setItem('jetswarm.token', tokenInput.value.trim()); connect(); });
const token = () => tokenInput.value.trim();

function say(text, error = false) {
  const m = $('message');
  m.textContent = text;
  m.className = 'message show' + (error ? ' error' : '');
  clearTimeout(say.timer);
  say.timer = setTimeout(() => { m.className = 'message'; m.textContent = ''; }, error ? 8000 : 4000);
}

function unsay() {
  clearTimeout(say.timer);
  $('message').className = 'message';
  $('message').textContent = '';
}

async function post(path, body) {
  const headers = { 'Content-Type': 'application/json' };
  if (token()) headers.Authorization = `Bearer ${token()}`;
  try {
    const res = await fetch(path, { method: 'POST', headers, body: JSON.stringify(body ?? {}) });
    const json = await res.json().catch(() => ({}));
    if (!res.ok) {
      say(`${path.replace('/api/', '')}: ${json.error || res.statusText} (HTTP ${res.status})`, true);
      if (res.status === 401) tokenInput.focus({ preventScroll: true });
    } else {
      say(`${json.topic} seq ${json.seq} sent; waiting for robot(s) ${json.expected.join(', ') || '(none live)'}`);
    }
    return { ok: res.ok, status: res.status, json };
  } catch (e) {
    say(`${path}: ${e}`, true);
    return { ok: false, status: 0, json: {} };
  }
}

// ---- e-stop: the button and the space bar, wherever the focus is ---------------------------------
function estop() {
  post('/api/estop', {});
  document.body.classList.add('estopped');
  if (document.activeElement && document.activeElement !== document.body) document.activeElement.blur();
}
$('estop').addEventListener('click', estop);
// Capture phase, default prevented on both edges: space must never also "click" a focused button
// (Resume!) or type into a field.
document.addEventListener('keydown', (e) => {
  if (e.code === 'Space' || e.key === ' ') { e.preventDefault(); e.stopPropagation(); if (!e.repeat) estop(); }
}, true);
document.addEventListener('keyup', (e) => { if (e.code === 'Space' || e.key === ' ') { e.preventDefault(); e.stopPropagation(); } }, true);
$('resume').addEventListener('click', () => post('/api/resume', {}));

// ---- map: a click selects the robot under it; Shift+click (or goal mode) sends the goal; path mode
// collects waypoints -------------------------------------------------------------------------------
const canvas = $('map');
canvas.addEventListener('click', (e) => {
  if (map.wasDrag()) return;  // the end of a pan, not a click
  const [x, y] = map.clientToWorld(e.clientX, e.clientY);
  const p = [+x.toFixed(3), +y.toFixed(3)];
  if ($('path-mode').checked) {
    map.pathDraft.push(p);
    $('path-send').disabled = $('path-clear').disabled = false;
    return;
  }
  if (e.shiftKey || $('goal-mode').checked) {
    post('/api/goal', { x_m: p[0], y_m: p[1], speed_mps: +$('g-speed').value, group: group() });
    return;
  }
  const r = map.robotAt(e.clientX, e.clientY);
  select(r ? r.id : null);
  if (!r) say('no robot there · Shift+click (or tick "goal") sends the leader to a point');
});
canvas.addEventListener('mousemove', (e) => {
  const [x, y] = map.clientToWorld(e.clientX, e.clientY);
  const goal = `send ${groupName(group())}'s leader there`;
  $('cursor').textContent = `x ${x.toFixed(2)} m, y ${y.toFixed(2)} m — ${$('path-mode').checked ? 'click: add a waypoint'
    : $('goal-mode').checked ? `click: ${goal}` : `click: select a robot, Shift+click: ${goal}`} · wheel: zoom, drag: pan`;
});

// ---- the selected robot: clicked on the map or in the table, or found by id ------------------------
function select(id, { show = false } = {}) {
  map.selected = id;
  if (id != null) {
    table.select(id);
    if (show) map.showRobot(id);
  } else {
    table.select(null);
  }
  showSelection();
}
function showSelection() {
  const id = map.selected;
  const r = id != null && snap ? snap.robots.find((x) => x.id === id) : null;
  const el = $('selection');
  el.classList.toggle('empty', id == null);
  el.dataset.robotId = id ?? '';
  setText(el, id == null ? '' : r
    ? `robot ${r.id} · group ${groupName(r.group)} · mode ${r.mode || '—'} · link ${r.link}${r.last_error ? ` · ${r.last_error}` : ''}`
    : `robot ${id}: not on the bus`);
}
table.onSelect = (id) => select(id, { show: true });
function find() {
  const text = $('find').value.trim();
  if (text === '') { select(null); return; }
  const id = Number(text);
  if (!Number.isInteger(id) || !snap || !snap.robots.some((r) => r.id === id)) {
    $('find').classList.add('bad');
    say(`no robot ${text} heard on the bus`, true);
    return;
  }
  $('find').classList.remove('bad');
  unsay();  // an earlier hint or error is not about this robot
  select(id, { show: true });
}
$('find').addEventListener('keydown', (e) => { if (e.key === 'Enter') { e.preventDefault(); find(); } });
$('find').addEventListener('change', find);
$('path-send').addEventListener('click', async () => {
  const r = await post('/api/path', { waypoints: map.pathDraft, speed_mps: +$('g-speed').value, group: group() });
  if (r.ok) { map.pathDraft = []; $('path-send').disabled = $('path-clear').disabled = true; }
});
$('path-clear').addEventListener('click', () => { map.pathDraft = []; $('path-send').disabled = $('path-clear').disabled = true; });
$('fit').addEventListener('click', () => map.fit());
// Another group: its own formation's leader in the Formation card (until the operator picks one).
$('grp').addEventListener('input', () => { $('f-leader').dataset.follow = '1'; if (snap) render(snap); });
$('f-leader').addEventListener('change', () => { delete $('f-leader').dataset.follow; });

// ---- formation and gains ---------------------------------------------------------------------------
$('f-send').addEventListener('click', () => {
  const members = $('f-members').value.split(/[ ,]+/).filter((m) => m !== '').map(Number);
  post('/api/formation', { leader: +$('f-leader').value, preset: $('f-preset').value, spacing_m: +$('f-spacing').value,
    group: group(), ...(members.length ? { members } : {}) });
});
$('p-send').addEventListener('click', () => {
  const params = {};
  for (const g of config.gains || []) params[g.name] = +$(`gain-${g.name}`).value;
  post('/api/params', { params, group: group() });
});

// ---- the live stream ---------------------------------------------------------------------------
let source = null;
function connect() {
  if (source) source.close();
  const q = config.watch_protected && token() ? `?token=${encodeURIComponent(token())}` : '';
  source = new EventSource(`/api/stream${q}`);
  // Latest wins: a snapshot that arrives while one waits to be taken in replaces it (the taking in, 5-10 ms
  // at 100 robots, once per turn of the event loop, however many arrived), so a page that fell behind is
  // current again at its next turn instead of working through a queue of old states (issue 34: 9 s).
  source.onmessage = (e) => {
    ++perf.received;
    if (pending == null) setTimeout(takeNewest, 0); else ++pendingSkipped;
    pending = e.data;
  };
  source.addEventListener('estop', (e) => showEstop(JSON.parse(e.data), 'event'));
  source.onerror = () => { setBadge($('link'), 'bad', 'reconnecting'); };
}

let pending = null, pendingSkipped = 0;
function takeNewest() {
  const text = pending;
  pending = null;
  if (text == null) return;
  perf.skips.push(pendingSkipped); if (perf.skips.length > 4000) perf.skips.splice(0, 2000);
  pendingSkipped = 0;
  handle(text);
}

// One stream message: the snapshot taken in, the table and cards brought up to date.
function handle(text) {
  ++perf.handled;
  const t0 = performance.now();
  snap = JSON.parse(text);
  lastMessageAt = t0;
  map.update(snap);
  plots.update(snap);
  render(snap);
  perf.note(perf.messages, t0);
}

// The group the operator's commands go to ("" = the default group).
const group = () => $('grp').value.trim();
const groupName = groupLabel;

function setBadge(el, cls, text) {
  if (el.className !== `badge ${cls}`) el.className = `badge ${cls}`;
  setText(el, text);
}
const fmt = (v, digits = 2) => (v == null || !isFinite(v) ? '—' : v.toFixed(digits));
const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[c]);

function render(s) {
  setBadge($('link'), 'ok', `live · ${s.robots.length} robot(s)`);
  showEstop(s.estop, 'snapshot');
  // Each broker apart (a standby pair: two, by the broker_id of its stats); one silent for 3 s says so.
  const brokers = s.brokers || (s.broker ? [s.broker] : []);
  setText($('broker'), brokers.length
    ? brokers.map((b) => {
      const name = brokers.length > 1 ? `broker ${b.id}` : 'broker';
      return b.age_s > 3
        ? `${name} silent ${fmt(b.age_s, 0)} s`
        : `${name} up ${fmt(b.uptime_s, 0)} s · ${b.subscribers} sub / ${b.publishers} pub · ${fmt(b.messages_per_s, 0)} msg/s`;
    }).join(' | ')
    : 'no broker stats yet');

  // groups: as the robots' states confirm them (null: in no group, idle)
  const groups = [...new Set(s.robots.filter((r) => r.group != null).map((r) => r.group))].sort();
  const list = groups.map((g) => `<option value="${esc(g)}">`).join('');
  if ($('grp-list').innerHTML !== list) $('grp-list').innerHTML = list;
  const members = (g) => s.robots.filter((r) => r.group === g).map((r) => r.id);
  setText($('grp-now'), groups.length
    ? `on the bus: ${groups.map((g) => { const m = members(g); return `${groupName(g)} (${m.length > 12 ? `${m.length} robots` : m.join(' ')})`; }).join(', ')}`
    : 'no robot in a group yet');
  map.groups = groups;
  map.group = group();
  plots.group = group();

  table.update(s, groups);
  showSelection();
  // The selected group's formation and task (each group keeps its own; docs/PROTOCOL.md 4a).
  const g = group();
  const f = formations(s).find((x) => (x.group ?? '') === g);
  const leader = f ? f.leader_id : null;
  // leader select keeps the operator's choice; defaults to the selected group's leader
  const sel = $('f-leader');
  const ids = s.robots.map((r) => String(r.id));
  if ([...sel.options].map((o) => o.value).join() !== ids.join()) {
    const keep = sel.value || (leader != null ? String(leader) : ids[0]);
    sel.innerHTML = ids.map((id) => `<option>${id}</option>`).join('');
    sel.value = ids.includes(keep) ? keep : ids[0] || '';
  }
  if (sel.dataset.follow && leader != null && ids.includes(String(leader))) { sel.value = String(leader); delete sel.dataset.follow; }
  const others = formations(s).filter((x) => x !== f).map((x) => groupName(x.group ?? ''));
  setText($('f-now'), (f
    ? `${groupName(g)} now: ${f.preset ? `${f.preset}, ${fmt(f.spacing_m)} m` : 'custom followers'}, leader ${f.leader_id}, ${f.setpoints.length + 1} robots (seq ${f.seq})`
    : `no formation set for ${groupName(g)}`) + (others.length ? ` · also: ${others.join(', ')}` : ''));
  const t = tasks(s).find((x) => (x.group ?? '') === g);
  setText($('g-now'), t && t.task === 'path' && t.path
    ? `${groupName(g)} path: ${t.path.waypoints.length} waypoint(s) at ${fmt(t.path.speed_mps)} m/s`
    : t && t.goal ? `${groupName(g)} goal (${fmt(t.goal.x_m)}, ${fmt(t.goal.y_m)}) m at ${fmt(t.goal.speed_mps)} m/s · Shift+click the map to move it`
      : `no goal for ${groupName(g)} · Shift+click the map to set one`);
  setText($('p-now'), s.params ? `sent: ${Object.entries(s.params.values).map(([k, v]) => `${k}=${v}`).join(', ')}` : '');

  // commands and their per-robot confirmation: a chip per robot for a few, else a count and the
  // robots that did not confirm; rewritten only when it changed (ages in whole seconds).
  const html = (s.commands || []).slice(0, 8).map((c) => {
    const chip = (r) => `<span class="chip ${r.confirmed ? 'yes' : c.status === 'pending' ? '' : 'no'}"
      title="${esc(r.error || '')}">${r.confirmed ? '✓' : c.status === 'pending' ? '…' : '✗'} ${r.id}</span>`;
    const yes = c.robots.filter((r) => r.confirmed);
    const chips = c.robots.length <= 12 ? c.robots.map(chip).join('')
      : `<span class="chip yes">✓ ${yes.length}/${c.robots.length}</span>${c.robots.filter((r) => !r.confirmed).slice(0, 12).map(chip).join('')}`;
    const errs = c.robots.filter((r) => r.error && !r.confirmed).slice(0, 4).map((r) => `<div class="muted">${r.id}: ${esc(r.error)}</div>`).join('');
    return `<li data-seq="${c.seq}" data-status="${c.status}" data-group="${esc(c.group ?? '')}"><b>${esc(c.topic)}</b>${c.group != null ? ` <span class="muted">${esc(groupName(c.group))}</span>` : ''} ${esc(c.status.replace('_', ' '))}
      <span class="muted">${c.age_s == null ? '' : `${Math.floor(c.age_s)} s ago`}</span>${chips}${errs}</li>`;
  }).join('') || '<li class="muted">none sent from here yet</li>';
  if (html !== render.commands) { $('commands').innerHTML = html; render.commands = html; }
}

// The e-stop's word, from its own event or from a snapshot, whichever is newer (by its version): an older
// snapshot taken in after the event never puts the header back.
let estopShown = -1;
function showEstop(e, via) {
  const version = e ? e.version ?? 0 : 0;
  if (version < estopShown || (version === estopShown && via === 'snapshot')) return;
  estopShown = version;
  if (!e) setBadge($('estop-state'), 'warn', 'e-stop unknown');
  else if (e.engaged) setBadge($('estop-state'), 'bad', 'E-STOP ENGAGED');
  else setBadge($('estop-state'), 'ok', 'running');
  document.body.classList.toggle('estopped', !!(e && e.engaged));
  perf.estops.push({ at: Date.now(), via, version, engaged: !!(e && e.engaged), handled: perf.handled });
  if (perf.estops.length > 100) perf.estops.shift();
}

// Text set only when it changed: no layout work for an unchanged line.
function setText(el, text) { if (el.textContent !== text) el.textContent = text; }

function frame() {
  const t0 = performance.now();
  map.draw();
  plots.draw();
  perf.note(perf.draws, t0);
  if (snap && performance.now() - lastMessageAt > 2000) setBadge($('link'), 'bad', 'no data');
  requestAnimationFrame(frame);
}

async function start() {
  try {
    config = await (await fetch('/api/config')).json();
  } catch (e) {
    say(`cannot reach the dashboard server: ${e}`, true);
  }
  $('f-preset').innerHTML = (config.presets || []).map((p) => `<option>${p}</option>`).join('');
  $('g-speed').max = config.max_speed_mps;
  // The gains, their units, defaults and bounds: the server's table (jetswarm::model), not a copy here.
  $('gains').innerHTML = (config.gains || []).map((g) => `<label title="${esc(g.doc)} (${g.min_open ? '(' : '['}${g.min}, ${g.max}])">
    ${esc(g.name.replace(/_per_s2?$/, ''))} <input id="gain-${esc(g.name)}" type="number" step="any" min="${g.min}" max="${g.max}"
    value="${g.default}"> ${esc(g.unit.replace('^2', '²'))}</label>`).join('');
  connect();
  requestAnimationFrame(frame);
}

// For tests and the console: the map's coordinate transform and the newest snapshot.
window.jetswarm = { map, table, snapshot: () => snap, estop, perf, handle, select };
start();
