// Meshopt updates against Draco updates in the browser viewer (issue 11): Debian's chromium,
// headless with software WebGL, driven by npm playwright-core, against the real handcast-server
// on a port the kernel gives (--port 0) with tests/web/viewer-config.json ("hand" at 60 Hz).
//
//   node tests/web/meshopt.test.mjs [--server build/release/server/app/handcast-server]
//
// One page with ?updates=draco watches "hand" at level 2 alone, then a page with the default
// (meshopt updates) beside it; with the replay paused, the frames both pages decoded (kept with
// ?keepFrames) are compared vertex by vertex: the same positions and stretch within one grid
// step. Then the meshopt page alone. Each page's decode time per update (decode start → vertex
// data; Draco's through DRACOLoader's worker, as the viewer decodes it) is printed, the median
// of FIGURE_UPDATES after the first WARM_UP (wasm compiled, JIT warm): a figure for
// docs/performance.md, never asserted (machines are noisy). Exit status 0 pass, 1 fail, 77
// skipped (chromium, playwright-core, the built viewer or the server is missing); with
// HANDCAST_REQUIRE_ASSETS=1 a missing one fails instead.
import { spawn } from 'node:child_process';
import { existsSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const root = resolve(dirname(fileURLToPath(import.meta.url)), '../..');
const args = process.argv.slice(2);
const arg = (name, fallback) => { const i = args.indexOf(name); return i >= 0 ? args[i + 1] : fallback; };
const serverBin = resolve(arg('--server', join(root, 'build/release/server/app/handcast-server')));
const chromiumBin = process.env.HANDCAST_CHROMIUM ?? '/usr/bin/chromium';
const TOKEN = 'meshopt-test-token';
const FIGURE_UPDATES = 120;
const WARM_UP = 20;

function skip(why) {
  if (process.env.HANDCAST_REQUIRE_ASSETS === '1') {
    console.log(`FAIL required (HANDCAST_REQUIRE_ASSETS=1): ${why}`);
    process.exit(1);
  }
  console.log(`skipped: ${why}`);
  process.exit(77);
}
if (!existsSync(chromiumBin)) skip(`${chromiumBin} not found (scripts/setup.sh --tests installs Debian's chromium)`);
if (!existsSync(join(root, 'clients/web/dist/index.html'))) skip('the viewer is not built (npm run build:web)');
if (!existsSync(serverBin)) skip(`${serverBin} not found (build handcast-server first)`);
const playwrightPath = join(root, 'node_modules/playwright-core/index.mjs');
if (!existsSync(playwrightPath)) skip('npm playwright-core not installed (npm ci)');
const { chromium } = await import(pathToFileURL(playwrightPath).href);

let passed = 0;
let failed = 0;
function check(ok, what, detail = '') {
  if (ok) { passed++; console.log(`ok   ${what}${detail ? ` (${detail})` : ''}`); }
  else { failed++; console.log(`FAIL ${what}${detail ? `: ${detail}` : ''}`); }
  return ok;
}
const sleep = (ms) => new Promise((res) => setTimeout(res, ms));
const quantile = (xs, q) => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length ? s[Math.min(s.length - 1, Math.ceil(q * s.length) - 1)] : NaN;
};
const hc = (page) => page.evaluate(() => JSON.parse(JSON.stringify(window.handcast)));
const meshoptDecoded = (u) => u.counts.meshopt_chained + u.counts.meshopt_keyframe;
async function waitFor(page, what, predicate, argument, timeoutMs = 30000) {
  try {
    await page.waitForFunction(predicate, argument, { timeout: timeoutMs, polling: 100 });
    return true;
  } catch {
    const h = await page.evaluate(() => ({ ...window.handcast.updates, decodeMs: undefined, level: window.handcast.lod.level, errors: window.handcast.errors })).catch(() => ({}));
    console.log(`     (waited ${timeoutMs / 1000} s for ${what}: ${JSON.stringify(h)})`);
    return false;
  }
}

// The server on ports the kernel gives; its first line names the HTTP one.
let serverLog = '';
const server = spawn(serverBin, ['--config', join(root, 'tests/web/viewer-config.json'), '--port', '0', '--tcp-port', '0', '--token', TOKEN],
  { stdio: ['ignore', 'pipe', 'pipe'] });
const keep = (d) => { serverLog = (serverLog + d).slice(-20000); };
server.stdout.on('data', keep);
server.stderr.on('data', keep);
let browser = null;
try {
  let base = null;
  for (const deadline = Date.now() + 30000; !base && Date.now() < deadline; await sleep(100)) {
    if (server.exitCode !== null) throw new Error(`handcast-server exited with ${server.exitCode}`);
    const m = /viewer at (http:\/\/[^/\s]+)\//.exec(serverLog);
    if (m) base = m[1];
  }
  if (!base) throw new Error('handcast-server did not say its port within 30 s');
  browser = await chromium.launch({
    executablePath: chromiumBin, headless: true,
    args: ['--no-sandbox', '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run',
      '--disable-extensions', '--disable-background-timer-throttling', '--disable-renderer-backgrounding',
      '--disable-backgrounding-occluded-windows', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'],
  });
  const pageErrors = [];
  const open = async (what, query) => {
    const context = await browser.newContext({ viewport: { width: 800, height: 500 } });
    const page = await context.newPage();
    page.on('pageerror', (e) => pageErrors.push(`${what}: ${e.message}`));
    await page.goto(`${base}/?stream=hand&lod=2&token=${TOKEN}&keepFrames=64${query}`, { waitUntil: 'domcontentloaded' });
    return { context, page };
  };

  // 1. Draco updates alone.
  const draco = await open('draco page', '&updates=draco');
  const dracoTimed = await waitFor(draco.page, 'Draco updates at level 2', (n) => window.handcast.lod.level === 2 &&
    window.handcast.updates.decodeMs.draco.length >= n, FIGURE_UPDATES + WARM_UP, 90000);
  const hd = await hc(draco.page);
  check(dracoTimed && hd.updates.requested === 'draco' && hd.updates.format === 'draco' && meshoptDecoded(hd.updates) === 0 && hd.decodeErrors === 0,
    '?updates=draco: the page asks for Draco updates alone and decodes them', JSON.stringify(hd.updates.counts));
  const dracoTimes = hd.updates.decodeMs.draco.slice(-FIGURE_UPDATES);
  const dracoBytes = hd.bytesPerFrame;

  // 2. Meshopt beside it; paused, no frame is produced and both keep what they decoded last.
  const meshopt = await open('meshopt page', '');
  check(await waitFor(meshopt.page, 'meshopt updates at level 2', () => window.handcast.lod.level === 2 && window.handcast.updates.counts.meshopt_chained >= 10),
    'the default page decodes meshopt updates at level 2, chained ones among them', JSON.stringify((await hc(meshopt.page)).updates.counts));
  await meshopt.page.evaluate(() => window.handcast.control('pause'));
  await waitFor(meshopt.page, 'paused', () => window.handcast.playback?.playing === false);
  await sleep(1500);
  const keptDraco = new Set((await draco.page.evaluate(() => window.handcast.keptFrames()))
    .filter((f) => f.kind === 'draco' && f.lod === 2).map((f) => f.sequence));
  const both = (await meshopt.page.evaluate(() => window.handcast.keptFrames()))
    .filter((f) => f.kind.startsWith('meshopt') && f.lod === 2 && keptDraco.has(f.sequence)).slice(-6);
  const record = (await hc(meshopt.page)).streams.find((x) => x.name === 'hand');  // its grid: PROTOCOL.md section 5
  const step = record.grid_range_m / (2 ** record.position_bits - 1);
  const stretchStep = 1 / (2 ** record.compression_bits - 1);
  let maxDelta = 0, maxStretchDelta = 0, sameShape = true;
  for (const f of both) {
    const a = await draco.page.evaluate((q) => window.handcast.keptFrame(q), f.sequence);
    const b = await meshopt.page.evaluate((q) => window.handcast.keptFrame(q), f.sequence);
    if (!a || !b || a.positions.length !== b.positions.length || a.positions.length !== 3 * record.vertex_counts[2] || !a.stretch !== !b.stretch) {
      sameShape = false;
      continue;
    }
    for (let i = 0; i < a.positions.length; i++) maxDelta = Math.max(maxDelta, Math.abs(a.positions[i] - b.positions[i]));
    for (let i = 0; a.stretch && i < a.stretch.length; i++) maxStretchDelta = Math.max(maxStretchDelta, Math.abs(a.stretch[i] - b.stretch[i]));
  }
  check(both.length >= 2 && sameShape && maxDelta <= step * 1.001 && maxStretchDelta <= stretchStep * 1.001,
    'the same level-2 frames decoded from meshopt and from Draco updates: the same vertices within a grid step',
    `${both.length} frames (${both.map((f) => `${f.sequence} ${f.kind}`).join(', ')}), max |Δ| ${maxDelta.toExponential(2)} m ` +
    `(step ${step.toExponential(2)} m), stretch ${maxStretchDelta.toExponential(2)} (step ${stretchStep.toExponential(2)})`);
  await meshopt.page.evaluate(() => window.handcast.control('play'));
  await draco.context.close();

  // 3. Meshopt alone.
  const hm0 = await hc(meshopt.page);
  const meshoptTimed = await waitFor(meshopt.page, 'meshopt updates alone', (n) => window.handcast.updates.counts.meshopt_chained +
    window.handcast.updates.counts.meshopt_keyframe >= n, meshoptDecoded(hm0.updates) + FIGURE_UPDATES, 90000);
  const hm = await hc(meshopt.page);
  check(meshoptTimed && hm.decodeErrors === 0 && hm.updates.counts.draco === 0 && hm.updates.format === 'meshopt',
    'the meshopt page alone: its updates decode, no decode error', JSON.stringify(hm.updates.counts));
  const meshoptTimes = hm.updates.decodeMs.meshopt.slice(-FIGURE_UPDATES);
  const overlay = await meshopt.page.textContent('#o-updates');
  check(/^meshopt · \d+ % chained · decode [\d.]+ ms$/.test(overlay), 'the overlay shows the update format in use', overlay);
  await meshopt.context.close();
  check(pageErrors.length === 0, 'no uncaught page errors', pageErrors.join(' | '));
  const fmt = (xs) => `median ${quantile(xs, 0.5).toFixed(3)} ms, p90 ${quantile(xs, 0.9).toFixed(3)} ms`;
  console.log(`     figure: browser decode per level-2 update (${record.vertex_counts[2]} vertices, headless chromium, software GL, ` +
    `${FIGURE_UPDATES} updates each): meshopt ${fmt(meshoptTimes)} (${Math.round(hm.bytesPerFrame)} B/frame; ` +
    `${hm.updates.counts.meshopt_chained} chained, ${hm.updates.counts.meshopt_keyframe} against the keyframe); ` +
    `Draco ${record.delta_format} ${fmt(dracoTimes)} (${Math.round(dracoBytes)} B/frame)`);
} catch (e) {
  check(false, 'the test ran to the end', e.stack ?? String(e));
} finally {
  await browser?.close().catch(() => {});
  server.kill('SIGTERM');
}
if (failed) console.log(`--- server log (tail) ---\n${serverLog.slice(-3000)}`);
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
