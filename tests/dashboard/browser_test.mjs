// The dashboard in a real browser (Debian's chromium, driven by playwright-core) against the whole
// system the C++ harness started. Prints "mark <what>" as it acts (the harness checks the bus at
// those moments) and "FAIL <why>" before exiting 1.
//   node browser_test.mjs URL TOKEN SCREENSHOT_DIR NODE_PREFIX (where playwright-core is installed)
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { createRequire } from 'node:module';

const [url, token, shots, prefix] = process.argv.slice(2);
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

const profile = mkdtempSync(join(tmpdir(), 'jetswarm-chromium-'));
let context;
// Our own bound, below the harness's 150 s: close chromium ourselves rather than be SIGKILLed and
// leave it running.
const watchdog = setTimeout(async () => {
  log('FAIL the browser script ran over 120 s');
  if (context) await context.close().catch(() => {});
  rmSync(profile, { recursive: true, force: true, maxRetries: 10, retryDelay: 100 });  // chromium may still be writing
  process.exit(1);
}, 120000);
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

  // 1. The map and the table show the three robots, moving (the harness resumed them).
  await until(page, 'three robots listed', 15000, () =>
    document.querySelectorAll('#robots tbody tr[data-robot-id]').length === 3);
  if (!(await allMove(page, 0.05, 3000))) fail('the three robots do not move on the page');
  log('mark moving');

  // 2. A click on the map sets the goal: ahead-left of the leader, far enough that it is still on its
  // way when the e-stop comes (a robot at its goal would not move again on resume).
  // Clicks a goal ahead-left of the leader (1.4-1.6 m, clear of obstacles, on the map); returns it, as sent.
  const clickGoal = async () => {
    const s = await page.evaluate(() => window.jetswarm.snapshot());
    const L = s.robots.find((r) => r.id === s.formation.leader_id).pose;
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
    await page.mouse.click(cx, cy);
    const sent = await until(page, 'the clicked goal shows as the current goal', 5000, (before) => {
      const now = window.jetswarm.snapshot();
      return now.goal && now.task === 'goal' && now.goal.seq !== before ? now.goal : null;
    }, s.goal ? s.goal.seq : null);
    return [g, sent];
  };
  const s0 = await page.evaluate(() => window.jetswarm.snapshot());
  const leaderId = s0.formation.leader_id;
  const L0 = s0.robots.find((r) => r.id === leaderId).pose;
  const [goal, sent] = await clickGoal();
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
    const [, again] = await clickGoal();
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
