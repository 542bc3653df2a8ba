// A long session in the browser viewer, to see whether memory grows: the real server, the page
// subscribed to "hand" at a level of detail, and every --every seconds, after a forced garbage
// collection, the page's JS heap, DOM nodes and event listeners (Chromium's Performance
// metrics), three's live GPU geometries and textures, and the resident memory of the whole
// Chromium process tree (browser, renderer, GPU, the decoder worker's wasm heap included).
// Not part of the test suite (it takes minutes); docs/performance.md gives its figures.
//
//   node tests/web/memory-soak.mjs [--minutes 5] [--every 20] [--lod 1] [--server BIN]
import { spawn } from 'node:child_process';
import { readdirSync, readFileSync } from 'node:fs';
import { createServer } from 'node:net';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const root = resolve(dirname(fileURLToPath(import.meta.url)), '../..');
const args = process.argv.slice(2);
const arg = (name, fallback) => { const i = args.indexOf(name); return i >= 0 ? args[i + 1] : fallback; };
const minutes = Number(arg('--minutes', 5));
const every = Number(arg('--every', 20));
const lod = Number(arg('--lod', 1));
const serverBin = resolve(arg('--server', join(root, 'build/server/app/handcast-server')));
const { chromium } = await import(pathToFileURL(join(root, 'node_modules/playwright-core/index.mjs')).href);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const freePort = () => new Promise((res) => { const s = createServer(); s.listen(0, '127.0.0.1', () => { const { port } = s.address(); s.close(() => res(port)); }); });

const marker = `--handcast-soak=${process.pid}`;
function treeRssMiB() {
  const procs = new Map();
  for (const d of readdirSync('/proc')) {
    if (!/^\d+$/.test(d)) continue;
    try {
      const stat = readFileSync(`/proc/${d}/stat`, 'utf8');
      const ppid = Number(stat.slice(stat.lastIndexOf(')') + 2).split(' ')[1]);
      const rss = Number(readFileSync(`/proc/${d}/statm`, 'utf8').split(' ')[1]) * 4096;
      const cmd = readFileSync(`/proc/${d}/cmdline`, 'utf8');
      procs.set(Number(d), { ppid, rss, cmd });
    } catch { /* gone */ }
  }
  const roots = [...procs].filter(([, p]) => p.cmd.includes(marker)).map(([pid]) => pid);
  const inTree = new Set(roots);
  let grew = true;
  while (grew) {
    grew = false;
    for (const [pid, p] of procs) if (!inTree.has(pid) && inTree.has(p.ppid)) { inTree.add(pid); grew = true; }
  }
  let total = 0;
  for (const pid of inTree) total += procs.get(pid).rss;
  return total / 2 ** 20;
}

const httpPort = await freePort(), tcpPort = await freePort();
const server = spawn(serverBin, ['--config', join(root, 'tests/web/viewer-config.json'), '--port', String(httpPort), '--tcp-port', String(tcpPort)], { stdio: 'ignore' });
await sleep(3000);
const browser = await chromium.launch({
  executablePath: process.env.HANDCAST_CHROMIUM ?? '/usr/bin/chromium', headless: true,
  args: ['--no-sandbox', '--disable-background-networking', '--disable-component-update', '--use-angle=swiftshader',
    '--enable-unsafe-swiftshader', '--disable-background-timer-throttling', '--disable-renderer-backgrounding', marker],
});
try {
  const page = await browser.newPage({ viewport: { width: 1000, height: 640 } });
  await page.goto(`http://127.0.0.1:${httpPort}/?stream=hand&lod=${lod}`);
  const cdp = await page.context().newCDPSession(page);
  await cdp.send('Performance.enable');
  await cdp.send('HeapProfiler.enable');
  console.log(`lod ${lod}, ${minutes} min, a sample every ${every} s (after a forced GC)`);
  console.log('   t_s  frames_decoded  js_heap_MiB  dom_nodes  listeners  gpu_geometries  chromium_rss_MiB');
  const samples = [];
  const end = Date.now() + minutes * 60000;
  const t0 = Date.now();
  for (;;) {
    await cdp.send('HeapProfiler.collectGarbage');
    const { metrics } = await cdp.send('Performance.getMetrics');
    const m = Object.fromEntries(metrics.map((x) => [x.name, x.value]));
    const h = await page.evaluate(() => ({ frames: window.handcast.framesDecoded, gpu: window.handcast.gpuMemory }));
    const s = { t: (Date.now() - t0) / 1000, frames: h.frames, heap: m.JSHeapUsedSize / 2 ** 20, nodes: m.Nodes, listeners: m.JSEventListeners, geometries: h.gpu?.geometries ?? 0, rss: treeRssMiB() };
    samples.push(s);
    console.log(`${s.t.toFixed(0).padStart(6)}  ${String(s.frames).padStart(14)}  ${s.heap.toFixed(2).padStart(11)}  ${String(s.nodes).padStart(9)}  ${String(s.listeners).padStart(9)}  ${String(s.geometries).padStart(14)}  ${s.rss.toFixed(0).padStart(16)}`);
    if (Date.now() >= end) break;
    await sleep(every * 1000);
  }
  const warm = samples[Math.min(2, samples.length - 1)], last = samples.at(-1);
  console.log(`from t=${warm.t.toFixed(0)} s to t=${last.t.toFixed(0)} s (${last.frames - warm.frames} frames): JS heap ${(last.heap - warm.heap >= 0 ? '+' : '')}${(last.heap - warm.heap).toFixed(2)} MiB, ` +
    `DOM nodes ${last.nodes - warm.nodes >= 0 ? '+' : ''}${last.nodes - warm.nodes}, Chromium RSS ${(last.rss - warm.rss >= 0 ? '+' : '')}${(last.rss - warm.rss).toFixed(0)} MiB`);
} finally {
  await browser.close();
  server.kill('SIGTERM');
}
