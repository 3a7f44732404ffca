// The dashboard in a real browser (Debian's chromium, driven by playwright-core) against the whole
// system the C++ harness started. Prints "mark <what>" as it acts (the harness checks the bus at
// those moments) and "FAIL <why>" before exiting 1.
//   node browser_test.mjs URL TOKEN SCREENSHOT_DIR NODE_PREFIX (where playwright-core is installed) [scale]
// Without `scale`: three robots (a Shift+click sets the goal, space e-stops, resume restarts). With it:
// the 100-robot world; the page makes groups east (1-50) and west (51-100) and gives each its goal; ten
// robots run swarm-fw (1-5, 51-54, 57; the harness kills robot 3): the draw time, the table by group and
// fault, ids on the map, robot 57 found by search, a click selecting a robot, zoom and pan, the redraw
// on resize, the e-stop shown ahead of queued snapshots.
import { mkdtempSync, rmSync } from 'node:fs';
import { loadavg, tmpdir } from 'node:os';
import { join } from 'node:path';
import { createRequire } from 'node:module';

const [url, token, shots, prefix, mode] = process.argv.slice(2);
const require = createRequire(join(prefix, 'node_modules', 'x.js'));
const { chromium } = require('playwright-core');

const log = (...a) => console.log(...a);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
function fail(why) { throw new Error(why); }

// Polls `fn` in the page until it returns a truthy value, or fails with `what` after `ms`.
async function until(page, what, ms, fn, arg) {
  const t0 = Date.now();
  for (;;) {
    const v = await page.evaluate(fn, arg).catch(() => null);
    if (v) return v;
    if (Date.now() - t0 > ms) fail(`${what} (not within ${ms / 1000} s)`);
    await sleep(100);
  }
}
const rows = () => [...document.querySelectorAll('#robots tbody tr[data-robot-id]')].map((tr) => ({
  id: +tr.dataset.robotId, mode: tr.dataset.mode, x: +tr.dataset.x, y: +tr.dataset.y }));

async function positions(page) {
  return Object.fromEntries((await page.evaluate(rows)).map((r) => [r.id, [r.x, r.y]]));
}
// Every robot moved more than `m` metres (as the page shows them) over `ms`.
async function allMove(page, m, ms) {
  const a = await positions(page);
  await sleep(ms);
  const b = await positions(page);
  const moved = Object.keys(a).map((id) => Math.hypot(b[id][0] - a[id][0], b[id][1] - a[id][1]));
  log(`moved over ${ms / 1000} s: ${moved.map((d) => d.toFixed(3)).join(', ')} m`);
  return moved.length === 3 && moved.every((d) => d > m);
}

// Clicks a goal ahead-left of the leader (1.4-1.6 m, clear of obstacles, on the map) for the group in
// the Group field; returns it, as sent. `leader`: the formation's newest leader unless given. A plain
// click selects a robot: the goal is a Shift+click, or (`goalMode`) a click with "goal" ticked.
async function clickGoal(page, leader, goalMode = false) {
  const s = await page.evaluate(() => window.jetswarm.snapshot());
  const L = s.robots.find((r) => r.id === (leader ?? s.formation.leader_id)).pose;
  const box = await page.locator('#map').boundingBox();
  let g = null, cx = 0, cy = 0;
  for (const dist of [1.6, 1.4])
    for (const deg of [60, 90, 30, -60, -30]) {
      if (g) break;
      const a = L.heading_rad + (deg * Math.PI) / 180;
      const p = [L.x_m + dist * Math.cos(a), L.y_m + dist * Math.sin(a)];
      // Well clear of obstacles: a goal inside one's avoidance circle is unreachable by design.
      if (s.obstacles.some((o) => Math.hypot(p[0] - o.x_m, p[1] - o.y_m) < o.radius_m + 0.7)) continue;
      const [x, y] = await page.evaluate(([gx, gy]) => window.jetswarm.map.worldToClient(gx, gy), p);
      if (x > box.x + 20 && x < box.x + box.width - 20 && y > box.y + 20 && y < box.y + box.height - 20)
        [g, cx, cy] = [p, x, y];
    }
  if (!g) fail('no point near the leader is on the map to click');
  if (goalMode) {
    await page.check('#goal-mode');
    await page.mouse.click(cx, cy);
    await page.uncheck('#goal-mode');
  } else {
    await page.keyboard.down('Shift');
    await page.mouse.click(cx, cy);
    await page.keyboard.up('Shift');
  }
  const sent = await until(page, 'the clicked goal shows as the current goal', 15000, (before) => {
    const now = window.jetswarm.snapshot();
    return now.goal && now.task === 'goal' && now.goal.seq !== before ? now.goal : null;
  }, s.goal ? s.goal.seq : null).catch(async (e) => {
    const said = await page.evaluate(() => [document.querySelector('#message').textContent, window.jetswarm.map.selected]);
    fail(`${e.message}; the page says "${said[0]}", selected ${said[1]}, clicked at ${cx.toFixed(0)}, ${cy.toFixed(0)}`);
  });
  return [g, sent];
}

async function demo(page) {
  // 1. The map and the table show the three robots, moving (the harness resumed them).
  await until(page, 'three robots listed', 15000, () =>
    document.querySelectorAll('#robots tbody tr[data-robot-id]').length === 3);
  if (!(await allMove(page, 0.05, 3000))) fail('the three robots do not move on the page');
  log('mark moving');
  // The harness runs a standby pair: the header names each broker (its stats' broker_id), not one alternating.
  const header = await until(page, 'the header shows both brokers up', 5000, () => {
    const t = document.querySelector('#broker').textContent;
    return (t.match(/broker [^|]+ up /g) || []).length === 2 && t;
  });
  log(`brokers: ${header}`);

  // 2. A Shift+click on the map sets the goal: ahead-left of the leader, far enough that it is still on its
  // way when the e-stop comes (a robot at its goal would not move again on resume).
  const s0 = await page.evaluate(() => window.jetswarm.snapshot());
  const leaderId = s0.formation.leader_id;
  const L0 = s0.robots.find((r) => r.id === leaderId).pose;
  const [goal, sent] = await clickGoal(page);
  const goalErr = Math.hypot(sent.x_m - goal[0], sent.y_m - goal[1]);
  log(`mark goal ${sent.x_m.toFixed(3)} ${sent.y_m.toFixed(3)} (click error ${(goalErr * 100).toFixed(1)} cm)`);
  if (goalErr > 0.05) fail(`the goal sent is ${goalErr} m from the point clicked`);
  await until(page, 'every robot confirmed the goal', 6000, (seq) => {
    const c = window.jetswarm.snapshot().commands.find((k) => k.seq === seq);
    return c && c.status === 'confirmed';
  }, sent.seq);
  const d0 = Math.hypot(goal[0] - L0.x_m, goal[1] - L0.y_m);
  await sleep(6000);
  const s1 = await page.evaluate(() => window.jetswarm.snapshot());
  const L1 = s1.robots.find((r) => r.id === leaderId).pose;
  const d1 = Math.hypot(goal[0] - L1.x_m, goal[1] - L1.y_m);
  const bearing = Math.atan2(goal[1] - L1.y_m, goal[0] - L1.x_m);
  const headingErr = Math.abs(Math.atan2(Math.sin(bearing - L1.heading_rad), Math.cos(bearing - L1.heading_rad)));
  log(`leader ${leaderId}: ${d0.toFixed(2)} m -> ${d1.toFixed(2)} m from the goal, heading error ${(headingErr * 180 / Math.PI).toFixed(0)} deg, mode ${s1.robots.find((r) => r.id === leaderId).mode}`);
  if (!(d0 - d1 > 0.25 || d1 < 0.15)) fail('the leader did not close in on the clicked goal');
  if (!(headingErr < Math.PI / 4 || d1 < 0.15)) fail('the leader is not heading to the clicked goal');
  await page.screenshot({ path: join(shots, 'dashboard.png'), fullPage: true });
  log('mark screenshot');

  // 3. The space bar e-stops, wherever the focus is (here: on the Resume button, the worst place).
  await page.focus('#resume');
  log('mark estop');
  await page.keyboard.press('Space');
  await until(page, 'every robot in estop after the space bar', 3000, () => {
    const r = [...document.querySelectorAll('#robots tbody tr[data-robot-id]')];
    return r.length === 3 && r.every((tr) => tr.dataset.mode === 'estop');
  });
  log('mark estopped');
  // 0.04 m: above the camera noise (5 mm per axis), far below 1.5 s of driving (0.18 m)
  if (await allMove(page, 0.04, 1500)) fail('robots still move after the e-stop');
  await page.screenshot({ path: join(shots, 'dashboard-estop.png') });

  // 4. Resume (the token is in the field) restarts them. On a slow machine the leader may have reached
  // the goal before the e-stop (and a robot at its goal does not move again): then a new goal first,
  // clicked while they are e-stopped.
  const s2 = await page.evaluate(() => window.jetswarm.snapshot());
  const L2 = s2.robots.find((r) => r.id === leaderId).pose;
  if (Math.hypot(goal[0] - L2.x_m, goal[1] - L2.y_m) < 0.4) {
    const [, again] = await clickGoal(page);
    log(`new goal ${again.x_m.toFixed(3)} ${again.y_m.toFixed(3)}: the first was reached before the e-stop`);
  }
  log('mark resume');
  await page.click('#resume');
  await until(page, 'robots leave estop after resume', 5000, () => {
    const r = [...document.querySelectorAll('#robots tbody tr[data-robot-id]')];
    return r.length === 3 && r.every((tr) => tr.dataset.mode !== 'estop');
  });
  if (!(await allMove(page, 0.1, 3000))) fail('the robots did not move again after resume');
  log('mark resumed');
}

// The Group field (commands go to this group), as an operator types it.
async function selectGroup(page, name) {
  await page.fill('#grp', name);
  await page.dispatchEvent('#grp', 'input');
}
async function scale(page) {
  const N = 100;
  const shown = () => [...document.querySelectorAll('#robots tbody tr[data-robot-id]')].filter((tr) => !tr.hidden).map((tr) => +tr.dataset.robotId);
  const formationSeqs = () => Object.fromEntries(window.jetswarm.snapshot().formations.map((f) => [f.group, f.seq]));
  // 1. All 100 listed (the world's poses), collapsed: no robot row shown.
  await until(page, `${N} robots listed`, 30000, (n) => document.querySelectorAll('#robots tbody tr[data-robot-id]').length === n, N);
  if ((await page.evaluate(shown)).length) fail('robot rows shown under collapsed groups at 100 robots');
  const badge = await page.textContent('#link');
  if (!badge.includes(`${N} robot`)) fail(`the header says "${badge}"`);

  // 2. Each group's formation from the page, with its group selected; the other group's stays.
  const sendFormation = async (group, leader, members) => {
    await selectGroup(page, group);
    await page.selectOption('#f-leader', String(leader));
    await page.selectOption('#f-preset', 'grid');
    await page.fill('#f-members', members.join(','));
    await page.fill('#f-spacing', '0.3');
    const before = await page.evaluate(formationSeqs);
    await page.click('#f-send');
    const after = await until(page, `${group}'s formation in the snapshot`, 15000, ([g, b]) => {
      const f = Object.fromEntries(window.jetswarm.snapshot().formations.map((x) => [x.group, x.seq]));
      return f[g] != null && f[g] !== b[g] ? f : null;
    }, [group, before]);
    for (const g of Object.keys(before)) if (g !== group && after[g] !== before[g]) fail(`${g}'s formation changed with ${group}'s`);
    return after[group];
  };
  const range = (a, b) => Array.from({ length: b - a + 1 }, (_, i) => a + i);
  const east = await sendFormation('east', 1, range(2, 50));
  const west = await sendFormation('west', 51, range(52, 100));
  log(`mark formation-east ${east}`);
  log(`mark formation-west ${west}`);
  const card = await until(page, "the Formation card shows west's formation", 15000, () => {
    const t = document.querySelector('#f-now').textContent;
    return t.startsWith('west now: grid') ? t : null;
  });
  log(`formation card: ${card}`);
  if (!card.startsWith('west now: grid, 0.30 m, leader 51, 50 robots') || !card.includes('also: east')) fail('the Formation card is not west\'s');
  // 3. Each group's goal, clicked on the map with its group selected: west's with "goal" ticked, east's
  // with Shift+click.
  const [, goalWest] = await clickGoal(page, 51, true);
  log(`mark goal-west ${goalWest.seq}`);
  await selectGroup(page, 'east');
  const [, goalEast] = await clickGoal(page, 1);
  log(`mark goal-east ${goalEast.seq}`);
  if (goalWest.group !== 'west' || goalEast.group !== 'east') fail('a goal went to another group than the one selected');
  const tasks = await page.evaluate(() => Object.fromEntries(window.jetswarm.snapshot().tasks.map((t) => [t.group, t.goal && t.goal.seq])));
  if (tasks.west !== goalWest.seq || tasks.east !== goalEast.seq) fail(`each group's goal not kept: ${JSON.stringify(tasks)}`);
  await page.click('#resume');
  log('mark resume');

  // 4. The table by group: east (robot 3 killed by the harness once it showed east: "link lost") first,
  // then the 90 robots without firmware ("none", no state), then west; all collapsed.
  const groups = await until(page, 'east 5 with "link lost" first, none 90, west 5', 30000, () => {
    const g = Object.fromEntries([...document.querySelectorAll('#robots tbody tr[data-group-row]')].map((tr, i) => [
      tr.dataset.groupRow, { index: i, count: +tr.dataset.count, worst: tr.dataset.worst, expanded: tr.dataset.expanded === 'true' }]));
    const e = g['g:east'], w = g['g:west'], n = g.none;
    return e && w && n && e.count === 5 && w.count === 5 && n.count === 90 && e.worst === 'link lost' &&
      n.worst === 'no state' && e.index < n.index && n.index < w.index ? g : null;
  });
  log(`groups: ${JSON.stringify(groups)}`);
  if (Object.values(groups).some((g) => g.expanded)) fail('the groups are not collapsed at 100 robots');
  await page.click('#robots tr[data-group-row="g:east"]');
  const eastRows = await page.evaluate(shown);
  log(`east opened: ${eastRows.join(' ')}`);
  if (eastRows.length !== 5 || eastRows[0] !== 3) fail('east did not open with robot 3 (lost) first');
  await page.click('#robots tr[data-group-row="g:east"]');
  if ((await page.evaluate(shown)).length) fail('east did not collapse again');

  // 5. The draw time and the stream's rate while the robots drive, over >= 300 frames.
  const t0 = await page.evaluate(() => performance.now());
  await until(page, '300 frames drawn and 150 messages received', 60000, (t) => {
    const p = window.jetswarm.perf.summary(t);
    return p.draw.n >= 300 && p.message.n >= 150;
  }, t0);
  const perf = await page.evaluate((t) => window.jetswarm.perf.summary(t), t0);
  const ms = (v) => (v == null ? '—' : v.toFixed(2));
  log(`DASHBOARD_FRAME|${N} robots|p50 ${ms(perf.draw.p50_ms)} ms|p99 ${ms(perf.draw.p99_ms)} ms|max ${ms(perf.draw.max_ms)} ms|` +
    `${perf.message.rate_hz.toFixed(1)} Hz|message p50 ${ms(perf.message.p50_ms)} ms p99 ${ms(perf.message.p99_ms)} ms|` +
    `${perf.draw.n} frames ${perf.message.n} messages|load ${loadavg()[0].toFixed(1)}`);
  // Robots drawn: the map's pixel under each of a few robots is not the background (drawn and read
  // in one task, so no robot moves in between).
  const drawn = await page.evaluate(() => {
    const { map } = window.jetswarm;
    map.draw();
    const ctx = map.canvas.getContext('2d');
    return map.snap.robots.filter((r) => r.pose && [1, 2, 30, 50, 51, 77, 100].includes(r.id)).map((r) => {
      const [px, py] = map.toPx(r.pose.x_m, r.pose.y_m);
      const d = ctx.getImageData(Math.round(px), Math.round(py), 1, 1).data;
      return [r.id, d[0] + d[1] + d[2] > 3 * 0x20];  // the background is #0d1014
    });
  });
  log(`drawn: ${JSON.stringify(drawn)}`);
  if (drawn.length !== 7 || !drawn.every(([, ok]) => ok)) fail('robots not drawn on the map');
  // 6. Ids at the fitted view: written where they fit (a crowd gets some), no two labels overlapping.
  const labels = await page.evaluate(() => { window.jetswarm.map.draw(); return window.jetswarm.map.labelled; });
  const overlapping = labels.filter((a, i) => labels.some((b, j) => j > i && a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1));
  log(`fitted: ${labels.length} ids written of ${N}, ${overlapping.length} overlapping`);
  if (!labels.length) fail('no robot id written on the map at 100 robots');
  if (overlapping.length) fail(`labels overlap: ${JSON.stringify(overlapping.slice(0, 3))}`);

  // 7. Find robot 57 by its id: its ring on the map (in view, zoomed until the ids fit), its id written,
  // the selection line, its row highlighted and scrolled into view in its (opened) group.
  await page.fill('#find', '57');
  await page.press('#find', 'Enter');
  const found = await until(page, 'robot 57 found: ringed, its row shown', 5000, () => {
    const { map } = window.jetswarm;
    map.draw();
    const h = map.haloOf();
    const tr = document.querySelector('#robots tr[data-robot-id="57"]');
    if (!h || !tr || tr.hidden) return null;
    // The ring's pixels: 16 points around it in the halo's colour (labels or a heading may cover a few).
    const ctx = map.canvas.getContext('2d');
    let ring = 0;
    for (let k = 0; k < 16; ++k) {
      const a = (k * Math.PI) / 8;
      const d = ctx.getImageData(Math.round(h.x + h.r * Math.cos(a)), Math.round(h.y + h.r * Math.sin(a)), 1, 1).data;
      if (d[0] > 200 && d[1] < 120 && d[2] > 190) ++ring;  // #ff3df2
    }
    const onCanvas = h.x > 0 && h.y > 0 && h.x < map.canvas.width && h.y < map.canvas.height;
    const box = tr.getBoundingClientRect();
    const group = document.querySelector(`#robots tr[data-group-row="${tr.dataset.group ? `g:${tr.dataset.group}` : 'none'}"]`);
    const onScreen = map.labelled.map((l) => l.id);
    const inView = map.snap.robots.filter((r) => {
      if (!r.pose) return false;
      const [px, py] = map.toPx(r.pose.x_m, r.pose.y_m);
      return px > 20 && py > 20 && px < map.canvas.width - 20 && py < map.canvas.height - 20;
    }).map((r) => r.id);
    return { selected: map.selected, ring, onCanvas, manual: !!map.manual, scale: map.view.scale,
      labelled57: onScreen.includes(57), inView: inView.length, labelledInView: inView.filter((id) => onScreen.includes(id)).length,
      info: document.querySelector('#selection').textContent, infoHidden: document.querySelector('#selection').classList.contains('empty'),
      rowSelected: tr.classList.contains('selected'), rowInViewport: box.top >= 0 && box.bottom <= window.innerHeight,
      group: tr.dataset.group, groupOpen: group && group.dataset.expanded === 'true' };
  });
  log(`found 57: ${JSON.stringify(found)}`);
  if (found.selected !== 57 || found.ring < 8 || !found.onCanvas) fail('robot 57 is not ringed on the map');
  if (!found.labelled57) fail("robot 57's id is not written on the map");
  if (found.labelledInView < 0.8 * found.inView) fail(`zoomed to 57, only ${found.labelledInView} of the ${found.inView} robots in view have their id`);
  if (found.infoHidden || !found.info.startsWith('robot 57 · group west · mode ')) fail(`the selection line says "${found.info}"`);
  if (!found.rowSelected || !found.rowInViewport || !found.groupOpen) fail("robot 57's row is not highlighted, in view, in its opened group");
  await page.screenshot({ path: join(shots, 'dashboard-100-find.png') });
  // One colour per robot: the dot in each shown row is the colour of its body on the map (read off the
  // body, on the side away from its heading line).
  const colours = await page.evaluate(() => {
    const { map } = window.jetswarm;
    map.draw();
    const ctx = map.canvas.getContext('2d');
    const rad = Math.max(0.07 * map.view.scale, 7 * map.dpr);
    return [...document.querySelectorAll('#robots tbody tr[data-robot-id]')].filter((tr) => !tr.hidden).map((tr) => {
      const id = +tr.dataset.robotId;
      const r = map.snap.robots.find((x) => x.id === id);
      const [px, py] = map.toPx(r.pose.x_m, r.pose.y_m);
      const h = r.pose.heading_rad;
      const d = ctx.getImageData(Math.round(px - 0.5 * rad * Math.cos(h)), Math.round(py + 0.5 * rad * Math.sin(h)), 1, 1).data;
      const dot = getComputedStyle(tr.querySelector('td .dot')).backgroundColor.match(/\d+/g).map(Number);
      const inView = px > 0 && py > 0 && px < map.canvas.width && py < map.canvas.height;
      return { id, inView, map: [d[0], d[1], d[2]], table: dot.slice(0, 3) };
    });
  });
  const differ = colours.filter((c) => c.inView && c.map.some((v, k) => Math.abs(v - c.table[k]) > 8));
  log(`colours (map vs table): ${JSON.stringify(colours.map((c) => [c.id, c.inView, c.map.join(','), c.table.join(',')]))}`);
  if (colours.filter((c) => c.inView).length < 2) fail('fewer than two shown robots in view to compare colours');
  if (differ.length) fail(`a robot's colour differs between the map and the table: ${JSON.stringify(differ)}`);

  // 8. A click on the map selects the robot nearest it (within a few pixels) and sends no goal; a click
  // on bare floor selects nothing.
  const goalSeq = () => { const g = window.jetswarm.snapshot().goal; return g ? g.seq : null; };
  const goalBefore = await page.evaluate(goalSeq);
  await page.click('#fit');
  const at52 = await page.evaluate(() => {
    const { map } = window.jetswarm;
    const r = map.snap.robots.find((x) => x.id === 52);
    return map.worldToClient(r.pose.x_m, r.pose.y_m);
  });
  await page.mouse.click(at52[0] + 3, at52[1] - 2);
  const picked = await page.evaluate(() => ({ selected: window.jetswarm.map.selected, info: document.querySelector('#selection').textContent }));
  log(`clicked beside 52: ${JSON.stringify(picked)}`);
  if (picked.selected !== 52 || !picked.info.startsWith('robot 52 · group west')) fail('a click beside robot 52 did not select it');
  const bare = await page.evaluate(() => {
    const { map } = window.jetswarm;
    const r = map.canvas.getBoundingClientRect();
    for (let y = r.top + 30; y < r.bottom - 30; y += 15)
      for (let x = r.left + 30; x < r.right - 30; x += 15) if (!map.robotAt(x, y, 20)) return [x, y];
    return null;
  });
  if (!bare) fail('no bare floor on the map to click');
  await page.mouse.click(bare[0], bare[1]);
  if ((await page.evaluate(() => window.jetswarm.map.selected)) !== null) fail('a click on bare floor kept a robot selected');
  await sleep(700);  // a goal the clicks sent would show by now
  if ((await page.evaluate(goalSeq)) !== goalBefore) fail('a plain click on the map sent a goal');
  // 57 again (for the screenshot), by search, at the fitted view.
  await page.fill('#find', '57');
  await page.press('#find', 'Enter');
  await page.click('#fit');
  await sleep(300);
  await page.screenshot({ path: join(shots, 'dashboard-100.png'), fullPage: true });

  // 9. Zoom about the cursor, pan by dragging (no goal sent by it), Fit shows everything again.
  const box = await page.locator('#map').boundingBox();
  const [cx, cy] = [box.x + box.width * 0.4, box.y + box.height * 0.5];
  const view = () => ({ ...window.jetswarm.map.view, manual: !!window.jetswarm.map.manual });
  // A first notch makes the view the operator's: the fitted view follows the robots as they drive out
  // of the bounds (they were shrunk by Fit), which would move the point under the cursor by itself.
  await page.mouse.move(cx, cy);
  await page.mouse.wheel(0, -200);
  await sleep(50);
  const v0 = await page.evaluate(view);
  const under0 = await page.evaluate(([x, y]) => window.jetswarm.map.clientToWorld(x, y), [cx, cy]);
  for (let k = 0; k < 3; ++k) { await page.mouse.wheel(0, -200); await sleep(50); }
  const v1 = await page.evaluate(view);
  const under1 = await page.evaluate(([x, y]) => window.jetswarm.map.clientToWorld(x, y), [cx, cy]);
  const slip = Math.hypot(under1[0] - under0[0], under1[1] - under0[1]);
  log(`wheel: scale ${v0.scale.toFixed(1)} -> ${v1.scale.toFixed(1)} px/m, the point under the cursor moved ${(slip * 1000).toFixed(1)} mm`);
  if (!(v1.scale > v0.scale * 1.5) || !v1.manual) fail('the wheel did not zoom in');
  if (slip > 0.01) fail('the wheel did not zoom about the cursor');
  const goalBefore2 = await page.evaluate(goalSeq);
  await page.mouse.down();
  for (let k = 1; k <= 10; ++k) await page.mouse.move(cx + 12 * k, cy + 8 * k);
  await page.mouse.up();
  const v2 = await page.evaluate(view);
  const dpr = await page.evaluate(() => window.devicePixelRatio || 1);
  log(`drag 120, 80 px: the origin moved ${((v2.ox - v1.ox) / dpr).toFixed(1)}, ${((v2.oy - v1.oy) / dpr).toFixed(1)} px`);
  if (Math.abs((v2.ox - v1.ox) / dpr - 120) > 2 || Math.abs((v2.oy - v1.oy) / dpr - 80) > 2) fail('the drag did not pan the map');
  await sleep(700);  // a goal the drag sent would show by now
  if ((await page.evaluate(goalSeq)) !== goalBefore2) fail('the drag sent a goal');
  const inView = () => {
    const { map } = window.jetswarm;
    const r = map.canvas.getBoundingClientRect();
    const robots = map.snap.robots.filter((x) => x.pose);
    return robots.filter((x) => {
      const [px, py] = map.worldToClient(x.pose.x_m, x.pose.y_m);
      return px >= r.left && px <= r.right && py >= r.top && py <= r.bottom;
    }).length + '/' + robots.length;
  };
  const zoomedIn = await page.evaluate(inView);
  // Zoomed in and panned away from it, robot 57 found again: brought back into view, centred.
  const where57 = () => {
    const { map } = window.jetswarm;
    const r = map.snap.robots.find((x) => x.id === 57);
    const [px, py] = map.toPx(r.pose.x_m, r.pose.y_m);
    return { x: px / map.canvas.width, y: py / map.canvas.height };
  };
  const away = await page.evaluate(where57);
  await page.fill('#find', '57');
  await page.press('#find', 'Enter');
  const back = await page.evaluate(where57);
  log(`57 found again: at ${away.x.toFixed(2)}, ${away.y.toFixed(2)} of the map before, ${back.x.toFixed(2)}, ${back.y.toFixed(2)} after`);
  // (zoomed 2.5x about a point between the two groups, 57 is off the map: else this checks nothing)
  if (!(away.x < 0 || away.x > 1 || away.y < 0 || away.y > 1)) fail('robot 57 is on the map before it is found again: the centring is not exercised');
  if (Math.abs(back.x - 0.5) > 0.05 || Math.abs(back.y - 0.5) > 0.05) fail('robot 57, off the map, was not centred when found');
  await page.click('#fit');
  const v3 = await page.evaluate(view);
  const fitted = await page.evaluate(inView);
  log(`robots on the map: ${zoomedIn} zoomed in, ${fitted} after Fit (scale ${v3.scale.toFixed(1)} px/m)`);
  if (v3.manual || fitted !== `${N}/${N}` || zoomedIn === fitted) fail('Fit did not show every robot again');
  await page.screenshot({ path: join(shots, 'dashboard-100-zoom.png') });

  // 10. A window resize: the map is drawn again at its new size at once, never left blank. An observer
  // made after the map's runs right after its resize, before the browser paints: it reads the canvas
  // there (no draw of its own) and counts drawn pixels under the robots.
  await page.evaluate(() => {
    const { map } = window.jetswarm;
    window.resizeSeen = [];
    new ResizeObserver(() => {
      const ctx = map.canvas.getContext('2d');
      let drawn = 0, robots = 0;
      for (const r of map.snap.robots) {
        if (!r.pose) continue;
        const [px, py] = map.toPx(r.pose.x_m, r.pose.y_m);
        if (px < 0 || py < 0 || px >= map.canvas.width || py >= map.canvas.height) continue;
        ++robots;
        const d = ctx.getImageData(Math.round(px), Math.round(py), 1, 1).data;
        if (d[0] + d[1] + d[2] > 3 * 0x20) ++drawn;
      }
      window.resizeSeen.push({ width: map.canvas.width, css: Math.round(map.canvas.getBoundingClientRect().width * (window.devicePixelRatio || 1)), robots, drawn });
    }).observe(map.canvas);
  });
  await page.setViewportSize({ width: 1100, height: 760 });
  const resized = await until(page, 'the map observed at its new size', 5000, () =>
    window.resizeSeen.find((x) => x.width === x.css && x.width < 1000) || null);
  log(`resized: ${JSON.stringify(resized)}`);
  if (!(resized.robots >= 50 && resized.drawn >= 0.9 * resized.robots)) fail('the map is blank (robots not drawn) right after a resize');
  // And it stays drawn: half a second later, read as it is (no draw of the test's own).
  await sleep(500);
  const later = await page.evaluate(() => {
    const { map } = window.jetswarm;
    const ctx = map.canvas.getContext('2d');
    const inside = map.snap.robots.filter((r) => r.pose).map((r) => map.toPx(r.pose.x_m, r.pose.y_m))
      .filter(([px, py]) => px >= 0 && py >= 0 && px < map.canvas.width && py < map.canvas.height);
    const drawn = inside.filter(([px, py]) => { const d = ctx.getImageData(Math.round(px), Math.round(py), 1, 1).data; return d[0] + d[1] + d[2] > 3 * 0x20; });
    return { robots: inside.length, drawn: drawn.length };
  });
  log(`0.5 s after the resize: ${JSON.stringify(later)}`);
  if (!(later.robots >= 50 && later.drawn >= 0.9 * later.robots)) fail('the map is blank (robots not drawn) 0.5 s after a resize');
  await page.setViewportSize({ width: 1400, height: 900 });

  // 11. The e-stop's state on the page: in an event of its own, shown as it arrives. Its time from the
  // request to the header (a figure for docs/PERFORMANCE.md, not asserted) ...
  const base = url.replace(/\/$/, '');
  await fetch(`${base}/api/config`);  // node's fetch loaded and warm: its first call alone takes 100+ ms here
  const estopAt = async () => {
    const t0 = Date.now();
    const r = await fetch(`${base}/api/estop`, { method: 'POST', body: '{}' });
    if (r.status !== 202) fail(`POST /api/estop answered ${r.status}`);
    log(`e-stop answered in ${Date.now() - t0} ms`);
    return t0;
  };
  const shownAfter = async (t0, engaged, what) => until(page, what, 5000, ([t, e]) =>
    window.jetswarm.perf.estops.find((x) => x.at >= t && x.engaged === e) || null, [t0, engaged]);
  const t1 = await estopAt();
  const first = await shownAfter(t1, true, 'the e-stop engaged in the header');
  log(`DASHBOARD_ESTOP|idle page|${first.at - t1} ms from the request to the header|via ${first.via}|load ${loadavg()[0].toFixed(1)}`);
  const tResume = Date.now();
  await page.click('#resume');
  await shownAfter(tResume, false, 'running again after resume');
  // ... and with the page busy for 1.5 s (a loaded machine, a slow page; under the server's 2 s write
  // timeout, beyond which a stream whose reader is stuck is closed) while snapshots queue and the
  // e-stop is pressed: once free, the page shows the e-stop before it takes in any queued snapshot
  // (one, already scheduled, at most), and takes in only the newest of the queued ones.
  const busy = page.evaluate(() => {
    const p = window.jetswarm.perf;
    const before = { received: p.received, handled: p.handled };
    const t = performance.now();
    while (performance.now() - t < 1500);  // the page's one thread, held
    return { ...before, receivedAtEnd: p.received, handledAtEnd: p.handled, freeAt: Date.now() };
  });
  await sleep(500);
  const t2 = await estopAt();
  const held = await busy;
  const second = await shownAfter(t2, true, 'the e-stop engaged in the header after the busy page');
  const after = await page.evaluate(() => ({ received: window.jetswarm.perf.received, handled: window.jetswarm.perf.handled,
    skips: window.jetswarm.perf.skips.slice(-40) }));
  log(`busy page: ${JSON.stringify(held)}; e-stop shown ${second.at - held.freeAt} ms after it was free, via ${second.via}, ` +
    `${second.handled - held.handledAtEnd} snapshot(s) taken in before; then ${JSON.stringify(after)}`);
  log(`DASHBOARD_ESTOP|page busy 1.5 s|${second.at - held.freeAt} ms from the page free to the header|via ${second.via}|load ${loadavg()[0].toFixed(1)}`);
  if (second.via !== 'event') fail('the e-stop was first shown from a snapshot, not its own event');
  if (second.handled - held.handledAtEnd > 1) fail(`the page took in ${second.handled - held.handledAtEnd} queued snapshots before showing the e-stop`);
  if (!(Math.max(...after.skips) >= 10)) fail('the page did not skip the snapshots queued while it was busy (latest wins)');
  await page.click('#resume');
}

const profile = mkdtempSync(join(tmpdir(), 'jetswarm-chromium-'));
let context;
// Our own bound, below the harness's (150 s, 200 s at scale): close chromium ourselves rather than be
// SIGKILLed and leave it running.
const boundS = mode === 'scale' ? 180 : 120;
const watchdog = setTimeout(async () => {
  log(`FAIL the browser script ran over ${boundS} s`);
  if (context) await context.close().catch(() => {});
  rmSync(profile, { recursive: true, force: true, maxRetries: 10, retryDelay: 100 });  // chromium may still be writing
  process.exit(1);
}, boundS * 1000);
try {
  context = await chromium.launchPersistentContext(profile, {
    executablePath: '/usr/bin/chromium',
    headless: true,
    viewport: { width: 1400, height: 900 },
    // The lab machine's network is closed: without these, chromium's background fetches are refused.
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  const page = context.pages()[0] || (await context.newPage());
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await page.goto(url, { waitUntil: 'load', timeout: 15000 });
  await page.fill('#token', token);
  await page.dispatchEvent('#token', 'change');
  await page.evaluate(() => document.activeElement.blur());  // focus off the field

  if (mode === 'scale') await scale(page);
  else await demo(page);
  if (errors.length) fail(`errors in the page: ${errors.join(' | ')}`);
  log('ok');
} catch (e) {
  log(`FAIL ${e.message}`);
  process.exitCode = 1;
} finally {
  clearTimeout(watchdog);
  if (context) await context.close().catch(() => {});
  rmSync(profile, { recursive: true, force: true, maxRetries: 10, retryDelay: 100 });  // chromium may still be writing
}
