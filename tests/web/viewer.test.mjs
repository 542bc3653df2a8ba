// The browser viewer in a real browser: Debian's chromium, headless with software WebGL
// (SwiftShader), driven by npm playwright-core, against the real handcast-server binary on free
// ports with tests/web/viewer-config.json (the replay stream "hand", which offers its mesh
// without wrinkles, and a live stream without wrinkles) and a token for control.
//
//   node tests/web/viewer.test.mjs [--server build/server/app/handcast-server] [--artifacts DIR]
//
// Checks, in order: frames decode and the vertex count matches /api/streams; the page
// acknowledges frames (FRAME_ACK: its count and the server's /metrics grow); with the default
// level of detail, auto, the server chooses the level and the overlay shows it and why; the
// screenshot of the hand is not blank; fixed levels 0, 1 and 2, and at level 2 with the page's
// CPU slowed down (software GL, a few frames a second) the latency stays bounded (flow control:
// p99 over 10 s ≤ 1.5 s; HANDCAST_WEB_CPU_SLOWDOWN, default 5); back to auto; wrinkles off
// and on again on "hand" (the same stream, re-subscribed with the option no_wrinkles; the
// switch hidden on "live", which does not offer it); pause, seek by dragging the
// timeline, speed, play and loop off until the replay ends, each followed by the server's
// PLAYBACK_STATE and stream state; control without the token is
// refused and shown; a live publisher that leaves is shown; WebXR "publish my hand" under npm
// iwer's emulated headset sends joint poses; the server is killed and restarted on the same
// ports and the page reconnects, resubscribes and decodes again. Per-frame updates are meshopt
// (the page's default, issue 11): counted by kind on every step (chained, and against the
// keyframe after frames skipped at level 2); tests/web/meshopt.test.mjs compares them with the
// Draco ones.
// Screenshots go to the artefacts folder (default build/test-artifacts/web). Exit status 0 pass,
// 1 fail, 77 skipped (chromium, playwright-core, the built viewer or the server is missing); with
// HANDCAST_REQUIRE_ASSETS=1 (scripts/test.sh) a missing one fails instead, as does a missing
// npm iwer (the WebXR step).
import { spawn } from 'node:child_process';
import { existsSync, mkdirSync, readFileSync } from 'node:fs';
import { createServer, connect } from 'node:net';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const root = resolve(dirname(fileURLToPath(import.meta.url)), '../..');
const args = process.argv.slice(2);
const arg = (name, fallback) => { const i = args.indexOf(name); return i >= 0 ? args[i + 1] : fallback; };
const serverBin = resolve(arg('--server', join(root, 'build/server/app/handcast-server')));
const artifacts = resolve(arg('--artifacts', join(root, 'build/test-artifacts/web')));
const chromiumBin = process.env.HANDCAST_CHROMIUM ?? '/usr/bin/chromium';
const config = join(root, 'tests/web/viewer-config.json');
const TOKEN = 'viewer-test-token';
const SKIP = 77;
const requireAssets = process.env.HANDCAST_REQUIRE_ASSETS === '1';
// The latency step at level 2 slows the page's CPU this many times (see there; 1: not at all).
const LEVEL2_CPU_SLOWDOWN = Number(process.env.HANDCAST_WEB_CPU_SLOWDOWN ?? 5);

function skip(why) {
  if (requireAssets) {
    console.log(`FAIL required (HANDCAST_REQUIRE_ASSETS=1): ${why}`);
    process.exit(1);
  }
  console.log(`skipped: ${why}`);
  process.exit(SKIP);
}
if (!existsSync(chromiumBin)) skip(`${chromiumBin} not found (scripts/setup.sh --tests installs Debian's chromium)`);
if (!existsSync(join(root, 'clients/web/dist/index.html'))) skip('the viewer is not built (npm run build:web; scripts/setup.sh runs it)');
if (!existsSync(serverBin)) skip(`${serverBin} not found (build handcast-server first)`);
const playwrightPath = join(root, 'node_modules/playwright-core/index.mjs');
if (!existsSync(playwrightPath)) skip('npm playwright-core not installed (npm ci)');
const { chromium } = await import(pathToFileURL(playwrightPath).href);
const protocol = await import(pathToFileURL(join(root, 'protocol/js/handcast-protocol.mjs')).href);

const started = Date.now();
let passed = 0;
let failed = 0;
const elapsed = () => `${((Date.now() - started) / 1000).toFixed(1)} s`;
function check(ok, what, detail = '') {
  if (ok) { passed++; console.log(`ok   ${what}${detail ? ` (${detail})` : ''}`); }
  else { failed++; console.log(`FAIL ${what}${detail ? `: ${detail}` : ''}`); }
  return ok;
}

function canListen(port) {
  return new Promise((res) => {
    const s = createServer();
    s.once('error', () => res(false));
    s.listen(port, '127.0.0.1', () => s.close(() => res(true)));
  });
}

// A free port below the kernel's ephemeral range: other tests running at the same time get their
// ports (servers on --port 0, every client socket) from that range, so none can take this one
// while the server is stopped for the restart step and comes back on the same port.
async function freePort() {
  let low = 32768;
  try { low = Number(readFileSync('/proc/sys/net/ipv4/ip_local_port_range', 'utf8').trim().split(/\s+/)[0]) || low; } catch { /* not Linux */ }
  const hi = low - 1, lo = Math.max(1024, hi - 12000);
  for (let i = 0; i < 100; i++) {
    const port = lo + Math.floor(Math.random() * (hi - lo));
    if (await canListen(port)) return port;
  }
  throw new Error(`no free port in ${lo}..${hi}`);
}

const httpPort = await freePort();
let tcpPort = await freePort();
while (tcpPort === httpPort) tcpPort = await freePort();
const base = `http://127.0.0.1:${httpPort}`;
let server = null;
let serverLog = '';

async function startServer() {
  server = spawn(serverBin, ['--config', config, '--port', String(httpPort), '--tcp-port', String(tcpPort), '--token', TOKEN],
    { stdio: ['ignore', 'pipe', 'pipe'] });
  const keep = (d) => { serverLog = (serverLog + d).slice(-20000); };
  server.stdout.on('data', keep);
  server.stderr.on('data', keep);
  const deadline = Date.now() + 30000;
  while (Date.now() < deadline) {
    if (server.exitCode !== null) throw new Error(`handcast-server exited with ${server.exitCode}:\n${serverLog}`);
    try {
      const r = await fetch(`${base}/healthz`);
      if (r.ok) return;
    } catch { /* not listening yet */ }
    await sleep(100);
  }
  throw new Error(`handcast-server did not answer /healthz within 30 s:\n${serverLog}`);
}

async function stopServer() {
  if (!server || server.exitCode !== null) return;
  const exited = new Promise((res) => server.once('exit', res));
  server.kill('SIGTERM');
  const t = setTimeout(() => server.kill('SIGKILL'), 10000);
  await exited;
  clearTimeout(t);
}

const sleep = (ms) => new Promise((res) => setTimeout(res, ms));
const hc = (page) => page.evaluate(() => {
  const h = window.handcast;
  return JSON.parse(JSON.stringify({ ...h, select: undefined, control: undefined, setLod: undefined }));
});
// The server's counter of FRAME_ACKs received (every connection), from /metrics.
async function frameAcksTotal() {
  const text = await (await fetch(`${base}/metrics`)).text();
  const line = text.split('\n').find((l) => l.startsWith('handcast_frame_acks_total '));
  return line ? Number(line.split(' ')[1]) : null;
}
const quantile = (xs, q) => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length ? s[Math.min(s.length - 1, Math.ceil(q * s.length) - 1)] : NaN;
};

async function waitFor(page, what, predicate, arg, timeoutMs = 20000) {
  try {
    await page.waitForFunction(predicate, arg, { timeout: timeoutMs, polling: 100 });
    return true;
  } catch {
    const h = await hc(page).catch(() => ({}));
    console.log(`     (waited ${timeoutMs / 1000} s for ${what}; window.handcast: ${JSON.stringify({ ...h, streams: h.streams?.map((s) => `${s.name}:${s.state}`) })})`);
    return false;
  }
}

// Pixel statistics of a region of a PNG, computed by the browser's own image decoder in a blank
// page: {sd: luminance standard deviation (0..255), blueOverRed: mean of (b − r) over the pixels
// that differ from the background}.
async function regionStats(browser, png, region) {
  const page = await browser.newPage();
  try {
    return await page.evaluate(async ({ b64, r }) => {
      const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
      const bmp = await createImageBitmap(new Blob([bytes], { type: 'image/png' }));
      const c = new OffscreenCanvas(bmp.width, bmp.height);
      const g = c.getContext('2d');
      g.drawImage(bmp, 0, 0);
      const d = g.getImageData(r.x, r.y, r.width, r.height).data;
      let sum = 0, sum2 = 0, br = 0, fg = 0;
      const n = d.length / 4;
      const bg = [d[0], d[1], d[2]];  // the region's corner is background
      for (let i = 0; i < d.length; i += 4) {
        const y = 0.2126 * d[i] + 0.7152 * d[i + 1] + 0.0722 * d[i + 2];
        sum += y; sum2 += y * y;
        if (Math.abs(d[i] - bg[0]) + Math.abs(d[i + 1] - bg[1]) + Math.abs(d[i + 2] - bg[2]) > 40) { br += d[i + 2] - d[i]; fg++; }
      }
      const mean = sum / n;
      return { sd: Math.sqrt(Math.max(0, sum2 / n - mean * mean)), blueOverRed: fg ? br / fg : 0, foreground: fg / n };
    }, { b64: png.toString('base64'), r: region });
  } finally {
    await page.close();
  }
}

// A publisher over raw TCP (the protocol's framing): one sample to the live stream, then it
// leaves.
async function publishOnceAndLeave(streamName) {
  const { encodeMessage, MessageReader, decodeMessage, Role } = protocol;
  const socket = connect(tcpPort, '127.0.0.1');
  const reader = new MessageReader();
  const got = [];
  socket.on('data', (chunk) => { for (const m of reader.push(chunk)) got.push(decodeMessage(m)); });
  await new Promise((res, rej) => { socket.once('connect', res); socket.once('error', rej); });
  socket.write(encodeMessage({ type: 'HELLO', protocol_version: 1, roles: Role.publisher, capabilities: 0, token: TOKEN, client_name: 'viewer.test' }));
  const deadline = Date.now() + 5000;
  while (!got.some((m) => m.type === 'WELCOME') && Date.now() < deadline) await sleep(20);
  for (let i = 0; i < 10; i++) {
    socket.write(encodeMessage({
      type: 'PUBLISH_SAMPLE', stream_id: 0, stream_name: streamName, format: 'angles', capture_us: protocol.nowUs(),
      joints: [{ index: 7, angles_rad: [0.4 + 0.05 * i, 0, 0] }], root: null,
    }));
    await sleep(40);
  }
  await sleep(300);
  socket.destroy();
  return got.filter((m) => m.type === 'ERROR');
}

// iwer bundled for the page (esbuild, as the viewer's build does), or null without iwer.
async function iwerInitScript() {
  if (!existsSync(join(root, 'node_modules/iwer/package.json'))) return null;
  const esbuild = await import(pathToFileURL(join(root, 'node_modules/esbuild/lib/main.js')).href);
  const out = await esbuild.build({
    stdin: {
      contents: "import { XRDevice, metaQuest3 } from 'iwer';\n" +
        'const device = new XRDevice(metaQuest3);\n' +
        'device.installRuntime({ forceInstall: true });\n' +
        "device.primaryInputMode = 'hand';\n" +
        'window.__iwerDevice = device;\n',
      resolveDir: root,
    },
    bundle: true, format: 'iife', write: false, logLevel: 'error',
  });
  return out.outputFiles[0].text;
}

let browser = null;
let exitCode = 0;
try {
  mkdirSync(artifacts, { recursive: true });
  await startServer();
  const streams = (await (await fetch(`${base}/api/streams`)).json()).streams;
  const handInfo = streams.find((s) => s.name === 'hand');
  check(!!handInfo, '/api/streams lists the replay stream "hand"');

  browser = await chromium.launch({
    executablePath: chromiumBin,
    headless: true,
    args: [
      '--no-sandbox', '--disable-background-networking', '--disable-component-update', '--disable-sync',
      '--disable-default-apps', '--no-first-run', '--disable-extensions', '--disable-features=Translate,MediaRouter',
      '--disable-background-timer-throttling', '--disable-renderer-backgrounding', '--disable-backgrounding-occluded-windows',
      '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist',
    ],
  });
  const context = await browser.newContext({ viewport: { width: 1000, height: 640 } });
  const page = await context.newPage();
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(e.message));
  await page.goto(`${base}/?stream=hand&token=${TOKEN}`);  // level of detail: the default, auto
  check(await page.evaluate(() => window.handcast?.webgl === true), 'WebGL works in headless chromium (SwiftShader)');

  // 1. Frames decode; the vertex count is the server's.
  check(await waitFor(page, 'frames to decode', () => window.handcast.framesDecoded >= 20 && window.handcast.keyframesDecoded >= 1, null, 30000),
    'frames decode (keyframe and per-frame updates)');
  let h = await hc(page);
  check(h.lod.level !== null && h.vertexCount === handInfo.vertex_counts[h.lod.level], 'vertex count at the level in use matches /api/streams',
    `level ${h.lod.level}: ${h.vertexCount} vs ${handInfo.vertex_counts[h.lod.level]}`);
  check(h.framesDecoded > h.keyframesDecoded, 'delta frames decode too', `${h.framesDecoded} frames, ${h.keyframesDecoded} keyframes`);
  const meshoptDecoded = (u) => u.counts.meshopt_chained + u.counts.meshopt_keyframe;
  check(h.updates.requested === 'meshopt' && (h.serverCapabilities & protocol.Capability.meshopt_updates) !== 0 && h.updates.format === 'meshopt' &&
    h.updates.counts.meshopt_chained > 0 && h.updates.counts.draco === 0, 'the updates are meshopt (asked for by default, granted), chained ones among them',
  JSON.stringify(h.updates.counts));
  // Updates decode to the same hand as the keyframe (a wrong grid or vertex order would not):
  // the bounding box of a posed hand stays within a third of its keyframe's.
  const ratio = h.frameExtentM / h.keyframeExtentM;
  check(h.keyframeExtentM > 0.1 && h.keyframeExtentM < 0.5 && ratio > 0.67 && ratio < 1.5 && h.decodeErrors === 0,
    'updates decode to the hand (bounding box vs the keyframe\'s)',
    `keyframe ${h.keyframeExtentM.toFixed(3)} m, last frame ${h.frameExtentM.toFixed(3)} m, ${h.decodeErrors} decode errors`);
  await waitFor(page, 'a latency figure', () => window.handcast.lastLatencyMs !== null);
  h = await hc(page);
  // Capture → drawn on one host: positive, give or take the clock offset's error (≤ rtt / 2).
  check(h.lastLatencyMs !== null && h.lastLatencyMs > -(h.rttMs / 2 + 1) && h.lastLatencyMs < 5000, 'latency is measured',
    `${h.lastLatencyMs?.toFixed(1)} ms, rtt ${h.rttMs?.toFixed(1)} ms`);
  check(h.connection === 'open' && (h.roles & 0x04) !== 0, 'connected with the controller role (token)');
  check(h.streams.length === streams.length, 'the page lists every stream', h.streams.map((s) => s.name).join(', '));

  // 1b. Flow control and the automatic level of detail (PROTOCOL.md section 7).
  const acks0 = { page: h.acksSent, server: await frameAcksTotal() };
  check(acks0.page > 0 && acks0.server > 0, 'the page acknowledges frames (FRAME_ACK)',
    `${acks0.page} sent, the server counted ${acks0.server}; ${h.framesReceived} frames received`);
  check(h.lod.auto === true && h.subscribed?.auto === true && h.lod.requested === 'auto' && (h.serverCapabilities & protocol.Capability.auto_lod) !== 0,
    'the default level of detail is auto (SUBSCRIBE auto_lod)', JSON.stringify({ ...h.lod, history: undefined }));
  // The server starts at level 0 and climbs while the viewer keeps up; wait for its first change.
  const changed = await waitFor(page, 'a level change', () => window.handcast.lod.changes >= 1, null, 15000);
  if (changed) await waitFor(page, 'the new level on screen', () => window.handcast.lod.level === window.handcast.lod.history.at(-1).lod, null, 10000);
  h = await hc(page);
  const lastChange = h.lod.history.at(-1);
  check(changed && h.lod.level === lastChange?.lod && h.vertexCount === handInfo.vertex_counts[h.lod.level] && h.decodeErrors === 0,
    'auto: the server changes the level (STATUS) and the page decodes the new level',
    `level ${h.lod.level}, ${h.vertexCount} vertices; changes: ${h.lod.history.map((c) => `${c.previous}→${c.lod} (${c.reason})`).join(', ') || 'none'}`);
  await sleep(1200);  // the overlay refreshes once a second
  // "L · auto: REASON", as of its last refresh (the level may have changed since).
  const lodCell = await page.textContent('#o-lod');
  const shown = /^(\d) · auto: (.+)$/.exec(lodCell);
  h = await hc(page);
  check(!!shown && Number(shown[1]) < handInfo.vertex_counts.length && (shown[2] === 'auto' || h.lod.history.some((c) => c.reason === shown[2])),
    'the overlay shows the level and why', lodCell);

  // 2. A screenshot that shows the hand.
  await sleep(1500);  // overlay refreshes once a second
  const shot = await page.screenshot({ path: join(artifacts, 'viewer-hand-stretch.png') });
  const box = await page.locator('#view').boundingBox();
  const region = { x: Math.round(box.x + box.width * 0.3), y: Math.round(box.y + box.height * 0.2), width: Math.round(box.width * 0.4), height: Math.round(box.height * 0.6) };
  const coloured = await regionStats(browser, shot, region);
  check(coloured.sd > 8 && coloured.foreground > 0.05, 'the screenshot of the hand is not blank',
    `luminance std dev ${coloured.sd.toFixed(1)}, ${(100 * coloured.foreground).toFixed(0)} % of the hand region covered`);
  // The stretch map is mostly blue (little compression in this recording); the skin is not.
  check(coloured.blueOverRed > 40, 'the stretch map colours the hand (mostly blue: little compression)', `mean b − r ${coloured.blueOverRed.toFixed(0)}`);
  await page.click('#stretch');
  await waitFor(page, 'resubscribe without stretch', () => window.handcast.subscribed && !window.handcast.subscribed.stretch && window.handcast.framesDecoded > 0);
  await sleep(800);
  const plain = await page.screenshot({ path: join(artifacts, 'viewer-hand-shaded.png') });
  const shaded = await regionStats(browser, plain, region);
  check(shaded.sd > 8 && shaded.foreground > 0.05, 'the shaded hand (stretch map off) is not blank', `luminance std dev ${shaded.sd.toFixed(1)}`);
  check(shaded.blueOverRed < 0, 'stretch map off: skin colour, not the ramp', `mean b − r ${shaded.blueOverRed.toFixed(0)}`);
  await page.click('#stretch');

  // 3. Fixed levels of detail, latency at the heaviest, back to auto; wrinkles.
  await page.selectOption('#lod', '0');
  check(await waitFor(page, 'lod 0', (n) => window.handcast.subscribed?.lod === 0 && window.handcast.vertexCount === n, handInfo.vertex_counts[0]),
    'lod 0 decodes with its vertex count', String(handInfo.vertex_counts[0]));
  await page.selectOption('#lod', '1');
  check(await waitFor(page, 'lod 1', (n) => window.handcast.lod.level === 1 && window.handcast.vertexCount === n, handInfo.vertex_counts[1]),
    'lod 1 decodes with its vertex count', String(handInfo.vertex_counts[1]));
  await page.selectOption('#lod', '2');
  const fixed2 = await waitFor(page, 'lod 2', (n) => window.handcast.lod.level === 2 && window.handcast.vertexCount === n && window.handcast.lod.auto === false, handInfo.vertex_counts[2]);
  h = await hc(page);
  check(fixed2 && h.subscribed.lod === 2 && !h.subscribed.auto && /lod=2/.test(page.url()), 'picking level 2 fixes it at 2',
    `level ${h.lod.level}, auto ${h.lod.auto}, ${h.vertexCount} vertices vs ${handInfo.vertex_counts[2]}, ${page.url()}`);
  // Flow control: the server sends a slow viewer only what it finishes, so what it draws stays
  // recent (without it, frames queue in the socket and latency grows to seconds). A slow viewer:
  // level 2 with software GL, and the page's CPU throttled LEVEL2_CPU_SLOWDOWN times (DevTools
  // CPU throttling), so that it decodes only a few level-2 frames a second on any machine.
  const cdp = await context.newCDPSession(page);
  await cdp.send('Emulation.setCPUThrottlingRate', { rate: LEVEL2_CPU_SLOWDOWN });
  await sleep(1500);  // past the switch, and the page slowed down
  const before2 = await hc(page);
  const acksBefore2 = await frameAcksTotal();
  await sleep(10000);
  const after2 = await hc(page);
  await cdp.send('Emulation.setCPUThrottlingRate', { rate: 1 });
  await cdp.detach();
  const fresh = Math.min(after2.latencySamples - before2.latencySamples, after2.recentLatenciesMs.length);
  const lat2 = after2.recentLatenciesMs.slice(after2.recentLatenciesMs.length - fresh);
  const p99 = quantile(lat2, 0.99);
  // Frames the server skipped for this slow viewer are followed by updates against the keyframe.
  const skipped2 = after2.droppedByServer - before2.droppedByServer;
  const fallbacks2 = after2.updates.counts.meshopt_keyframe - before2.updates.counts.meshopt_keyframe;
  check(after2.decodeErrors === before2.decodeErrors && meshoptDecoded(after2.updates) > meshoptDecoded(before2.updates) && after2.updates.counts.draco === 0 &&
    (skipped2 === 0 || fallbacks2 > 0), 'level 2, slowed down: meshopt updates decode, those after skipped frames against the keyframe',
  `${skipped2} skipped by the server, ${fallbacks2} against the keyframe, ` +
    `${after2.updates.counts.meshopt_chained - before2.updates.counts.meshopt_chained} chained, no decode error`);
  check(lat2.length >= 5 && p99 <= 1500, `level 2, CPU ${LEVEL2_CPU_SLOWDOWN}× slower: latency stays bounded (p99 ≤ 1500 ms over 10 s)`,
    `p99 ${p99.toFixed(0)} ms, median ${quantile(lat2, 0.5).toFixed(0)} ms over ${lat2.length} frames drawn ` +
    `(${((after2.framesDecoded - before2.framesDecoded) / 10).toFixed(1)} decoded/s, ${after2.droppedByServer - before2.droppedByServer} skipped by the server)`);
  const acksAfter2 = await frameAcksTotal();
  check(after2.acksSent > before2.acksSent && acksAfter2 > acksBefore2 && before2.acksSent > acks0.page,
    'acknowledgements keep coming (the page\'s count and the server\'s /metrics grow)',
    `page ${acks0.page} → ${before2.acksSent} → ${after2.acksSent}, server ${acks0.server} → ${acksBefore2} → ${acksAfter2}`);
  // Back to auto: the server starts the subscription again at level 0.
  await page.selectOption('#lod', 'auto');
  check(await waitFor(page, 'auto again', (n) => window.handcast.lod.auto && window.handcast.subscribed?.auto && window.handcast.lod.level === 0 &&
    window.handcast.vertexCount === n, handInfo.vertex_counts[0]),
  'back to auto: the server chooses again, from level 0', JSON.stringify({ ...(await hc(page)).lod, history: undefined }));
  const wrinklesEnabled = await page.isVisible('#wrinkles') && await page.isEnabled('#wrinkles');
  check(wrinklesEnabled, 'the wrinkles switch is offered on "hand" (its record offers no_wrinkles)',
    JSON.stringify((await hc(page)).streams.map((s) => [s.name, s.options])));
  if (wrinklesEnabled) {
    const before = await hc(page);
    await page.click('#wrinkles');
    check(await waitFor(page, 'wrinkles off', (k) => window.handcast.subscribed?.name === 'hand' && window.handcast.subscribed?.options === 1 &&
      window.handcast.keyframesDecoded > k, before.keyframesDecoded),
    'wrinkles off re-subscribes "hand" with the option no_wrinkles and decodes its keyframe');
    const off = await hc(page);
    check(await waitFor(page, 'frames without wrinkles', (n) => window.handcast.framesDecoded >= n + 5, off.framesDecoded, 10000),
      'frames without wrinkles keep decoding', `${(await hc(page)).framesDecoded - off.framesDecoded} frames decoded`);
    check(off.subscribed.stream_id === before.subscribed.stream_id && off.decodeErrors === before.decodeErrors && off.errors.length === before.errors.length,
      'the same stream id, no decode error, no ERROR', JSON.stringify(off.errors.slice(before.errors.length)));
    const offLater = await hc(page);
    check(meshoptDecoded(offLater.updates) > meshoptDecoded(off.updates) && offLater.decodeErrors === off.decodeErrors,
      'without wrinkles the updates are meshopt too', `${meshoptDecoded(offLater.updates) - meshoptDecoded(off.updates)} decoded`);
    await page.click('#wrinkles');
    await waitFor(page, 'wrinkles on again', () => window.handcast.subscribed?.name === 'hand' && window.handcast.subscribed?.options === 0);
    const back = await hc(page);
    check(await waitFor(page, 'frames with wrinkles again', (n) => window.handcast.framesDecoded >= n + 5, back.framesDecoded, 10000),
      'wrinkles on again: frames of the default variant decode',
      `${(await hc(page)).framesDecoded - back.framesDecoded} frames decoded`);
  }

  // 4. Replay control: pause, seek by dragging the timeline, play.
  check(await waitFor(page, 'playback state', () => window.handcast.playback?.playing === true), 'PLAYBACK_STATE shows "hand" playing');
  await page.click('#play');
  check(await waitFor(page, 'paused', () => window.handcast.playback?.playing === false), 'pause: the server reports paused');
  await sleep(500);
  const pausedAt = (await hc(page)).playback.position_s;
  await sleep(700);
  h = await hc(page);
  check(Math.abs(h.playback.position_s - pausedAt) < 1e-6, 'paused position holds', `${pausedAt.toFixed(3)} s`);
  const slider = await page.locator('#seek').boundingBox();
  const y = slider.y + slider.height / 2;
  await page.mouse.move(slider.x + slider.width * 0.1, y);
  await page.mouse.down();
  for (let i = 1; i <= 8; i++) await page.mouse.move(slider.x + slider.width * (0.1 + 0.08 * i), y, { steps: 2 });
  await page.mouse.up();
  const duration = h.playback.duration_s;
  const target = duration * 0.74;  // the slider's 10 % + 8 × 8 %
  check(await waitFor(page, 'the seek', (t) => Math.abs(window.handcast.playback.position_s - t) < window.handcast.playback.duration_s * 0.06 && !window.handcast.playback.playing, target),
    'seek by dragging: the server reports the new position', `${(await hc(page)).playback.position_s.toFixed(3)} s, dragged to ~${target.toFixed(3)} s of ${duration.toFixed(3)}`);
  await page.selectOption('#speed', '0.5');
  check(await waitFor(page, 'speed 0.5', () => window.handcast.playback.speed === 0.5), 'speed: the server reports 0.5×');
  await page.click('#play');
  check(await waitFor(page, 'playing', () => window.handcast.playback.playing === true), 'play: the server reports playing');
  await page.selectOption('#speed', '1');
  await waitFor(page, 'speed 1', () => window.handcast.playback.speed === 1);
  await page.click('#loop');
  check(await waitFor(page, 'loop off', () => window.handcast.playback.loop === false), 'loop off: the server reports it');
  check(await waitFor(page, 'the end of the replay', () => /ended/.test(window.handcast.streamEvent ?? '') && /ended/.test(document.getElementById('banner').textContent), null, 15000),
    'a replay that ends is shown', (await hc(page)).streamEvent ?? 'nothing');
  await page.click('#loop');
  await waitFor(page, 'loop on', () => window.handcast.playback.loop === true);
  await sleep(300);
  // Looping again, the server may have gone on playing by itself; if not, play.
  if ((await page.textContent('#play')) === '▶') await page.click('#play');
  check(await waitFor(page, 'playing after the end', () => window.handcast.playback.playing === true && window.handcast.playback.loop && window.handcast.streamEvent === null),
    'play after the end: playing again, looping');
  const streamState = (await hc(page)).streams.find((x) => x.name === 'hand')?.state;
  console.log(`     (the server's stream record for "hand" said "${streamState}" after the replay ended and restarted)`);
  h = await hc(page);
  check(!h.errors.some((e) => e.source === 'server'), 'no server errors with the token', JSON.stringify(h.errors.slice(-2)));

  // 5. Without the token, control is refused and the page says so; a live publisher leaving is shown.
  const page2 = await context.newPage();
  await page2.goto(`${base}/?stream=hand&lod=0&token=`);
  await waitFor(page2, 'a keyframe in the second page', () => window.handcast.keyframesDecoded >= 1 && window.handcast.playback !== null, null, 30000);
  check(((await hc(page2)).roles & 0x04) === 0, 'without the token the session has no controller role');
  await page2.click('#play');
  check(await waitFor(page2, 'the refusal', () => window.handcast.errors.some((e) => e.source === 'server' && e.related_type === 0x30)),
    'refused PLAYBACK_CONTROL is recorded', JSON.stringify((await hc(page2)).errors.at(-1) ?? null));
  const note = await page2.textContent('#control-note');
  check(/refused/.test(note), 'refused control is shown on the timeline', note);
  await page2.screenshot({ path: join(artifacts, 'viewer-control-refused.png') });
  await page2.evaluate(() => window.handcast.select('live'));
  await waitFor(page2, 'subscribed to live', () => window.handcast.subscribed?.name === 'live');
  check(!(await page2.isVisible('#wrinkles')), 'the wrinkles switch is hidden on "live" (configured without wrinkles: no option offered)');
  const publishErrors = await publishOnceAndLeave('live');
  check(publishErrors.length === 0, 'a publisher drives the live stream', JSON.stringify(publishErrors));
  check(await waitFor(page2, 'publisher gone', () => /left/.test(window.handcast.streamEvent ?? '') && !document.getElementById('banner').hidden),
    'the publisher leaving is shown', (await hc(page2)).streamEvent ?? 'nothing');
  await page2.close();

  // 6. WebXR "publish my hand", with npm iwer's emulated Quest 3 in hand-tracking mode installed
  // in the page before the viewer starts.
  const iwer = await iwerInitScript();
  if (!iwer) {
    if (requireAssets) check(false, 'npm iwer installed (HANDCAST_REQUIRE_ASSETS=1), for WebXR publishing');
    else console.log('skip WebXR publishing: npm iwer is not installed');
  } else {
    const xrContext = await browser.newContext({ viewport: { width: 800, height: 500 } });
    await xrContext.addInitScript({ content: iwer });
    const page3 = await xrContext.newPage();
    page3.on('pageerror', (e) => pageErrors.push(`xr page: ${e.message}`));
    await page3.goto(`${base}/?stream=live&lod=0&token=${TOKEN}`);
    check(await waitFor(page3, 'WebXR support', () => window.handcast.xr?.supported === true && window.handcast.subscribed?.name === 'live'),
      'the emulated headset offers immersive-vr: the publish button is shown', String(await page3.isVisible('#publish')));
    await page3.click('#publish');
    check(await waitFor(page3, 'joint samples', () => window.handcast.xr.publishing && window.handcast.xr.samplesSent >= 10),
      'publish my hand: tracked joints go out as PUBLISH_SAMPLE joint_poses', `${(await hc(page3)).xr.samplesSent} samples`);
    const caps = (await hc(page3)).serverCapabilities;
    if (caps & protocol.Capability.samples_joint_poses) {
      check(await waitFor(page3, 'the live stream to get its publisher', () => window.handcast.streams.some((s) => s.name === 'live' && s.publisher_present)),
        'the server takes the joint poses: "live" has a publisher');
      // local-floor poses (the hand ~1 m up, in front): root frames put the mesh where the hand
      // is, no sample refused by the semantic checks, no vertex clamped (issue 15).
      check(await waitFor(page3, 'a root frame of the published hand', () => window.handcast.root && window.handcast.framesDecoded > 5),
        'the mesh of the published hand arrives with its root', JSON.stringify((await hc(page3)).root));
      const placed = await hc(page3);
      check(placed.xr.referenceSpace === 'local-floor' && placed.root.position_m[1] > 0.5,
        'publish my hand in local-floor: the hand is shown where the headset has it (root above the floor)', JSON.stringify(placed.root.position_m));
      check(placed.xr.refused === 0, 'the emulated headset\'s joint poses pass the server\'s checks', `${placed.xr.refused} refused`);
      const metrics = await (await fetch(`${base}/metrics`)).text();
      check(/handcast_stream_clamped_vertices_total\{stream="live"\} 0\b/.test(metrics),
        'no vertex of the published hand clamped (/metrics)', (metrics.match(/handcast_stream_clamped_vertices_total\{stream="live"\} \S+/) ?? ['none'])[0]);
    } else {
      check(await waitFor(page3, 'the refusal of joint_poses', () => window.handcast.xr.refused > 0 && /refused/.test(document.getElementById('xr-note').textContent)),
        'this server does not take joint_poses yet (no samples_joint_poses capability): the refusal is shown', await page3.textContent('#xr-note'));
    }
    await page3.screenshot({ path: join(artifacts, 'viewer-webxr-publish.png') });
    await xrContext.close();
  }

  await page.bringToFront();  // a background tab draws nothing (no animation frames)

  // 7. Kill the server, restart it on the same ports: the page reconnects and decodes again.
  const beforeRestart = await hc(page);
  await stopServer();
  check(await waitFor(page, 'the disconnect', () => window.handcast.connection !== 'open'), 'the page sees the server go away');
  check(await waitFor(page, 'the banner', () => !document.getElementById('banner').hidden && /disconnected/.test(document.getElementById('banner').textContent), null, 5000),
    'a banner shows the disconnect');
  await page.screenshot({ path: join(artifacts, 'viewer-disconnected.png') });
  await startServer();
  check(await waitFor(page, 'reconnect', (s) => window.handcast.connection === 'open' && window.handcast.sessions > s, beforeRestart.sessions, 30000),
    'the page reconnects by itself');
  const decodedAtReconnect = (await hc(page)).framesDecoded;
  check(await waitFor(page, 'frames after reconnect', (n) => window.handcast.framesDecoded >= n + 20 && window.handcast.subscribed?.name === 'hand', decodedAtReconnect, 30000),
    'it resubscribes to "hand" and decodes again');
  const reconnected = await hc(page);
  check(meshoptDecoded(reconnected.updates) > meshoptDecoded(beforeRestart.updates) && reconnected.decodeErrors === beforeRestart.decodeErrors &&
    reconnected.updates.format === 'meshopt', 'after the reconnect the updates are meshopt again, no decode error',
  `${meshoptDecoded(reconnected.updates) - meshoptDecoded(beforeRestart.updates)} decoded since`);
  const drawn = (await hc(page)).framesDisplayed;
  check(await waitFor(page, 'frames drawn after reconnect', (n) => window.handcast.framesDisplayed >= n + 5 && window.handcast.fps > 0, drawn),
    'and draws them');
  await page.screenshot({ path: join(artifacts, 'viewer-reconnected.png') });
  check(pageErrors.length === 0, 'no uncaught page errors', pageErrors.join(' | '));
  h = await hc(page);
  console.log(`     figures: ${h.framesDecoded} frames decoded, ${h.keyframesDecoded} keyframes, ${h.fps.toFixed(1)} frames/s drawn, ` +
    `latency ${h.lastLatencyMs?.toFixed(1)} ms, ${Math.round(h.bytesPerFrame)} B/frame, dropped ${h.droppedByServer} by server / ${h.droppedByViewer} in the page, ${h.reconnects} reconnects, ` +
    `${h.acksSent} acks, level ${h.lod.level} (${h.lod.auto ? `auto: ${h.lod.reason}` : 'fixed'}), updates ${JSON.stringify(h.updates.counts)}`);
} catch (e) {
  check(false, 'the test ran to the end', e.stack ?? String(e));
} finally {
  await browser?.close().catch(() => {});
  await stopServer().catch(() => {});
}
if (failed) {
  console.log(`--- server log (tail) ---\n${serverLog.slice(-3000)}`);
  exitCode = 1;
}
console.log(`${passed} passed, ${failed} failed (${elapsed()}; screenshots in ${artifacts})`);
process.exit(exitCode);
