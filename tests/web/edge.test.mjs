// The browser viewer against an edge node (issue 6: "a viewer cannot tell an edge from the
// single server"): a real nats-server, a compute node and an edge node, and Debian's chromium
// opening the page the edge serves. The page must decode the hand, show the edge's vertex count,
// measure latency and control the replay through the edge (pause, then play), decode the Draco
// updates (the page asks for meshopt updates, which an edge does not offer); given both edges'
// addresses (?ws=a,b), it must move to the second edge when the first is killed.
//
//   node tests/web/edge.test.mjs --server build/server/app/handcast-server
//
// Exit status 0 pass, 1 fail, 77 skipped (chromium, nats-server, playwright-core, the built
// viewer or the server missing); with HANDCAST_REQUIRE_ASSETS=1 (scripts/test.sh) a missing one
// fails instead.
import { spawn, execFileSync } from 'node:child_process';
import { existsSync } from 'node:fs';
import { createServer } from 'node:net';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const root = resolve(dirname(fileURLToPath(import.meta.url)), '../..');
const args = process.argv.slice(2);
const arg = (name, fallback) => { const i = args.indexOf(name); return i >= 0 ? args[i + 1] : fallback; };
const serverBin = resolve(arg('--server', join(root, 'build/server/app/handcast-server')));
const chromiumBin = process.env.HANDCAST_CHROMIUM ?? '/usr/bin/chromium';
const SKIP = 77;
const skip = (why) => {
  if (process.env.HANDCAST_REQUIRE_ASSETS === '1') {
    console.log(`FAIL required (HANDCAST_REQUIRE_ASSETS=1): ${why}`);
    process.exit(1);
  }
  console.log(`skipped: ${why}`);
  process.exit(SKIP);
};
let natsBin = '';
try { natsBin = execFileSync('sh', ['-c', 'command -v nats-server'], { encoding: 'utf8' }).trim(); } catch { /* absent */ }
if (!natsBin) skip('nats-server not found (scripts/setup.sh installs it)');
if (!existsSync(chromiumBin)) skip(`${chromiumBin} not found (scripts/setup.sh --tests installs Debian's chromium)`);
if (!existsSync(join(root, 'clients/web/dist/index.html'))) skip('the viewer is not built (npm run build:web)');
if (!existsSync(serverBin)) skip(`${serverBin} not found`);
const playwrightPath = join(root, 'node_modules/playwright-core/index.mjs');
if (!existsSync(playwrightPath)) skip('npm playwright-core not installed (npm ci)');
const { chromium } = await import(pathToFileURL(playwrightPath).href);

let passed = 0, failed = 0;
function check(ok, what, detail = '') {
  if (ok) { passed++; console.log(`ok   ${what}${detail ? ` (${detail})` : ''}`); }
  else { failed++; console.log(`FAIL ${what}${detail ? `: ${detail}` : ''}`); }
  return ok;
}
const sleep = (ms) => new Promise((res) => setTimeout(res, ms));
const freePort = () => new Promise((res) => {
  const s = createServer();
  s.listen(0, '127.0.0.1', () => { const { port } = s.address(); s.close(() => res(port)); });
});

const children = [];
let log = '';
function start(bin, argv) {
  const p = spawn(bin, argv, { stdio: ['ignore', 'pipe', 'pipe'] });
  const keep = (d) => { log = (log + d).slice(-20000); };
  p.stdout.on('data', keep);
  p.stderr.on('data', keep);
  children.push(p);
  return p;
}
async function healthy(url, ms = 30000) {
  const deadline = Date.now() + ms;
  while (Date.now() < deadline) {
    try { if ((await fetch(url)).ok) return true; } catch { /* not yet */ }
    await sleep(100);
  }
  return false;
}

let browser;
try {
  const natsPort = await freePort(), edgePort = await freePort(), edgeTcp = await freePort();
  const edge2Port = await freePort(), edge2Tcp = await freePort();
  const nats = `nats://127.0.0.1:${natsPort}`;
  start(natsBin, ['-a', '127.0.0.1', '-p', String(natsPort)]);
  start(serverBin, ['--role', 'compute', '--nats', nats, '--node-name', 'web-c1', '--port', '0', '--tcp-port', '0']);
  const edge1 = start(serverBin, ['--role', 'edge', '--nats', nats, '--node-name', 'web-e1', '--port', String(edgePort), '--tcp-port', String(edgeTcp)]);
  // The page comes from the first edge; the second lets that origin open its WebSocket.
  start(serverBin, ['--role', 'edge', '--nats', nats, '--node-name', 'web-e2', '--port', String(edge2Port), '--tcp-port', String(edge2Tcp),
    '--allow-origin', `http://127.0.0.1:${edgePort}`]);
  const base = `http://127.0.0.1:${edgePort}`;
  if (!check(await healthy(`${base}/healthz`), 'the edge is up and connected to NATS')) throw new Error('edge not healthy');
  let hand;
  for (let i = 0; i < 100 && !hand; i++, await sleep(100)) hand = (await (await fetch(`${base}/api/streams`)).json()).streams.find((s) => s.name === 'hand');
  if (!check(!!hand, 'the edge lists the compute node\'s stream "hand"')) throw new Error('no stream');

  browser = await chromium.launch({
    executablePath: chromiumBin,
    headless: true,
    args: ['--no-sandbox', '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run',
      '--disable-extensions', '--disable-background-timer-throttling', '--disable-renderer-backgrounding',
      '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'],
  });
  const page = await browser.newPage({ viewport: { width: 800, height: 500 } });
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(e.message));
  const wsList = `ws://127.0.0.1:${edgePort}/ws,ws://127.0.0.1:${edge2Port}/ws`;
  check(await healthy(`http://127.0.0.1:${edge2Port}/healthz`), 'a second edge is up');
  await page.goto(`${base}/?stream=hand&lod=1&ws=${encodeURIComponent(wsList)}`);
  const waitFor = async (predicate, ms = 30000) => {
    try { await page.waitForFunction(predicate, null, { timeout: ms, polling: 100 }); return true; } catch { return false; }
  };
  check(await waitFor(() => window.handcast.framesDecoded >= 20 && window.handcast.keyframesDecoded >= 1), 'frames decode through the edge (keyframe and updates)');
  const h = await page.evaluate(() => ({ v: window.handcast.vertexCount, l: window.handcast.lastLatencyMs, e: window.handcast.errors }));
  check(h.v === hand.vertex_counts[1], 'vertex count at lod 1 is the stream\'s', `${h.v} vs ${hand.vertex_counts[1]}`);
  // The page asks for meshopt updates; an edge does not offer them: the Draco ones, and no decode error.
  const u = await page.evaluate(() => ({ ...window.handcast.updates, decodeErrors: window.handcast.decodeErrors }));
  check(u.requested === 'meshopt' && u.format === 'draco' && u.counts.draco > 0 && u.counts.meshopt_chained + u.counts.meshopt_keyframe === 0 &&
    u.decodeErrors === 0, 'an edge grants no meshopt updates: the page decodes the Draco ones', JSON.stringify(u.counts));
  check(await waitFor(() => window.handcast.lastLatencyMs !== null, 20000), 'latency is measured through the edge',
    `${(await page.evaluate(() => window.handcast.lastLatencyMs))?.toFixed(1)} ms`);
  check(await waitFor(() => window.handcast.playback !== null, 10000), 'the page has the replay\'s playback state');
  await page.evaluate(() => window.handcast.control('pause'));
  check(await waitFor(() => window.handcast.playback && !window.handcast.playback.playing, 10000), 'pause goes to the compute node and back');
  await page.evaluate(() => window.handcast.control('play'));
  check(await waitFor(() => window.handcast.playback && window.handcast.playback.playing, 10000), 'and play');
  // Kill the edge the page is on: it moves to the other address it was given and decodes again.
  const before = await page.evaluate(() => window.handcast.framesDecoded);
  const killed = Date.now();
  edge1.kill('SIGKILL');
  const resumed = await waitFor(`window.handcast.framesDecoded > ${before} + 5 && window.handcast.serverUrl.endsWith(':${edge2Port}/ws')`, 15000);
  check(resumed, 'the page moves to the second edge when the first is killed, and decodes again',
    `${Date.now() - killed} ms from the kill to 5 frames decoded, from ${await page.evaluate(() => window.handcast.serverUrl)}`);
  check(pageErrors.length === 0, 'no uncaught page errors', pageErrors.join('; '));
} catch (e) {
  check(false, 'edge viewer test', e.message);
} finally {
  if (browser) await browser.close().catch(() => {});
  for (const c of children.reverse()) c.kill('SIGTERM');
  await sleep(300);
  for (const c of children) if (c.exitCode === null) c.kill('SIGKILL');
}
if (failed) console.log(`--- cluster log (tail) ---\n${log.slice(-4000)}`);
console.log(`\n${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
