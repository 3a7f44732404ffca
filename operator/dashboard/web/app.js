// The dashboard page: one live event stream in, the operator's commands out (fetch, JSON). The map
// and plots redraw on animation frames from the newest snapshot; the stream is already coalesced
// by the server.
import { ArenaMap, robotColour, groupColour } from './map.js';
import { DistancePlots } from './plots.js';

const $ = (id) => document.getElementById(id);
const map = new ArenaMap($('map'));
const plots = new DistancePlots($('plots'));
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

// ---- map: click for the goal, or collect waypoints for a path ------------------------------------
const canvas = $('map');
canvas.addEventListener('click', (e) => {
  const [x, y] = map.clientToWorld(e.clientX, e.clientY);
  const p = [+x.toFixed(3), +y.toFixed(3)];
  if ($('path-mode').checked) {
    map.pathDraft.push(p);
    $('path-send').disabled = $('path-clear').disabled = false;
    return;
  }
  post('/api/goal', { x_m: p[0], y_m: p[1], speed_mps: +$('g-speed').value, group: group() });
});
canvas.addEventListener('mousemove', (e) => {
  const [x, y] = map.clientToWorld(e.clientX, e.clientY);
  $('cursor').textContent = `x ${x.toFixed(2)} m, y ${y.toFixed(2)} m — click to ${$('path-mode').checked ? 'add a waypoint' : 'send the leader there'}`;
});
$('path-send').addEventListener('click', async () => {
  const r = await post('/api/path', { waypoints: map.pathDraft, speed_mps: +$('g-speed').value, group: group() });
  if (r.ok) { map.pathDraft = []; $('path-send').disabled = $('path-clear').disabled = true; }
});
$('path-clear').addEventListener('click', () => { map.pathDraft = []; $('path-send').disabled = $('path-clear').disabled = true; });
$('fit').addEventListener('click', () => map.fit());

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
  source.onmessage = (e) => {
    snap = JSON.parse(e.data);
    lastMessageAt = performance.now();
    map.update(snap);
    plots.update(snap);
    render(snap);
  };
  source.onerror = () => { setBadge($('link'), 'bad', 'reconnecting'); };
}

// The group the operator's commands go to ("" = the default group).
const group = () => $('grp').value.trim();
const groupName = (g) => (g == null ? 'none' : g === '' ? 'default' : g);

function setBadge(el, cls, text) { el.className = `badge ${cls}`; el.textContent = text; }
const fmt = (v, digits = 2) => (v == null || !isFinite(v) ? '—' : v.toFixed(digits));
const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[c]);
const age = (s) => (s == null || !isFinite(s) || s > 1e6 ? 'never' : s < 1 ? `${(s * 1000).toFixed(0)} ms` : `${s.toFixed(1)} s`);

function render(s) {
  setBadge($('link'), 'ok', `live · ${s.robots.length} robot(s)`);
  const e = s.estop;
  if (!e) setBadge($('estop-state'), 'warn', 'e-stop unknown');
  else if (e.engaged) setBadge($('estop-state'), 'bad', 'E-STOP ENGAGED');
  else setBadge($('estop-state'), 'ok', 'running');
  document.body.classList.toggle('estopped', !!(e && e.engaged));
  $('broker').textContent = s.broker
    ? `broker up ${fmt(s.broker.uptime_s, 0)} s · ${s.broker.subscribers} sub / ${s.broker.publishers} pub · ${fmt(s.broker.messages_per_s, 0)} msg/s`
    : 'no broker stats yet';

  // groups: as the robots' states confirm them (null: in no group, idle)
  const groups = [...new Set(s.robots.filter((r) => r.group != null).map((r) => r.group))].sort();
  const list = groups.map((g) => `<option value="${esc(g)}">`).join('');
  if ($('grp-list').innerHTML !== list) $('grp-list').innerHTML = list;
  $('grp-now').textContent = groups.length
    ? `on the bus: ${groups.map((g) => `${groupName(g)} (${s.robots.filter((r) => r.group === g).map((r) => r.id).join(' ')})`).join(', ')}`
    : 'no robot in a group yet';
  map.groups = groups;

  // robots table
  const leader = s.formation ? s.formation.leader_id : null;
  const rows = s.robots.map((r) => {
    const p = r.pose;
    const link = r.link === 'ok' ? 'ok' : r.link === 'stale' ? 'warn' : 'bad';
    return `<tr data-robot-id="${r.id}" data-mode="${esc(r.mode || '')}" data-x="${p ? p.x_m : ''}" data-y="${p ? p.y_m : ''}">
      <td><span class="dot" style="background:${robotColour(r.id)}"></span>${r.id}${r.id === leader ? ' <b title="leader">L</b>' : ''}</td>
      <td data-group="${esc(r.group ?? '')}"><span class="dot" style="background:${groupColour(r.group, groups)}"></span>${esc(groupName(r.group))}</td>
      <td><span class="mode ${esc(r.mode || '')}">${esc(r.mode || '—')}</span></td>
      <td>${p ? `${fmt(p.x_m)}, ${fmt(p.y_m)}` : '—'}${r.lost ? ' <span class="muted">(lost)</span>' : ''}</td>
      <td>${p ? `${fmt((p.heading_rad * 180) / Math.PI, 0)}°` : '—'}</td>
      <td>${fmt(r.v_mps, 3)}</td>
      <td>${age(r.pose_age_s)}</td>
      <td><span class="badge ${link}">${esc(r.link)}${r.state_age_s != null ? ` ${age(r.state_age_s)}` : ''}</span></td>
      <td>${r.battery_v == null ? '<span class="muted">no monitor</span>' : `${fmt(r.battery_v, 2)} V`}</td>
      <td class="err">${esc(r.last_error || '')}</td></tr>`;
  });
  $('robots').tBodies[0].innerHTML = rows.join('') || '<tr><td colspan="10" class="muted">no robot heard yet</td></tr>';

  // leader select keeps the operator's choice; defaults to the formation's leader
  const sel = $('f-leader');
  const ids = s.robots.map((r) => String(r.id));
  if ([...sel.options].map((o) => o.value).join() !== ids.join()) {
    const keep = sel.value || (leader != null ? String(leader) : ids[0]);
    sel.innerHTML = ids.map((id) => `<option>${id}</option>`).join('');
    sel.value = ids.includes(keep) ? keep : ids[0] || '';
  }
  const f = s.formation;
  $('f-now').textContent = f
    ? `now: ${f.preset ? `${f.preset}, ${fmt(f.spacing_m)} m` : 'custom followers'}, leader ${f.leader_id} (seq ${f.seq})`
    : 'no formation set';
  $('g-now').textContent = s.task === 'path' && s.path
    ? `path: ${s.path.waypoints.length} waypoint(s) at ${fmt(s.path.speed_mps)} m/s`
    : s.goal ? `goal (${fmt(s.goal.x_m)}, ${fmt(s.goal.y_m)}) m at ${fmt(s.goal.speed_mps)} m/s · click the map to move it`
      : 'no goal · click the map to set one';
  $('p-now').textContent = s.params ? `sent: ${Object.entries(s.params.values).map(([k, v]) => `${k}=${v}`).join(', ')}` : '';

  // commands and their per-robot confirmation
  $('commands').innerHTML = (s.commands || []).slice(0, 8).map((c) => {
    const chips = c.robots.map((r) => `<span class="chip ${r.confirmed ? 'yes' : c.status === 'pending' ? '' : 'no'}"
      title="${esc(r.error || '')}">${r.confirmed ? '✓' : c.status === 'pending' ? '…' : '✗'} ${r.id}</span>`).join('');
    const errs = c.robots.filter((r) => r.error && !r.confirmed).map((r) => `<div class="muted">${r.id}: ${esc(r.error)}</div>`).join('');
    return `<li data-seq="${c.seq}" data-status="${c.status}"><b>${esc(c.topic)}</b> ${esc(c.status.replace('_', ' '))}
      <span class="muted">${age(c.age_s)} ago</span>${chips}${errs}</li>`;
  }).join('') || '<li class="muted">none sent from here yet</li>';
}

function frame() {
  map.draw();
  plots.draw();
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
window.jetswarm = { map, snapshot: () => snap, estop };
start();
