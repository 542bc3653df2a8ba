// The browser viewer served over https (issue 12): handcast-server with a certificate made here
// by `openssl` (tests/integration/make_test_certificates.sh), Debian's chromium trusting exactly
// that certificate's key (--ignore-certificate-errors-spki-list), and the page, opened at
// https://, must choose wss:// by itself and decode the finger.
//
//   node tests/web/https.test.mjs --server build/server/app/handcast-server
//
// Exit status 0 pass, 1 fail, 77 skipped (chromium, openssl, playwright-core, the built viewer or
// the server missing); with HANDCAST_REQUIRE_ASSETS=1 (scripts/test.sh) a missing one fails.
import { spawn, execFileSync } from 'node:child_process';
import { existsSync, mkdtempSync, writeFileSync } from 'node:fs';
import { createServer } from 'node:net';
import { tmpdir } from 'node:os';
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
const sh = (cmd) => execFileSync('sh', ['-c', cmd], { encoding: 'utf8' }).trim();
let opensslFound = true;
try { sh('command -v openssl'); } catch { opensslFound = false; }
if (!opensslFound) skip('openssl not found (scripts/setup.sh installs it)');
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

let server, browser, log = '';
try {
  const certs = mkdtempSync(join(tmpdir(), 'handcast-https-'));
  sh(`${join(root, 'tests/integration/make_test_certificates.sh')} ${certs}`);
  // Chromium trusts this key and no other: the page's and the WebSocket's certificate alike.
  const spki = sh(`openssl x509 -in ${certs}/server.crt -pubkey -noout | openssl pkey -pubin -outform der `
    + '| openssl dgst -sha256 -binary | base64');
  const config = join(certs, 'server.json');
  writeFileSync(config, JSON.stringify({
    format: 'handcast-server', version: 1,
    tls: { cert: `${certs}/server.crt`, key: `${certs}/server.key` },
    static_root: join(root, 'clients/web/dist'),
    streams: [{ name: 'finger', rig: join(root, 'configs/rigs/finger.json'), source: { type: 'flex-cycle', seconds: 2 }, lods: [0, 1] }],
  }));
  const port = await freePort();
  server = spawn(serverBin, ['--config', config, '--port', String(port), '--tcp-port', '0'], { stdio: ['ignore', 'pipe', 'pipe'] });
  const keep = (d) => { log = (log + d).slice(-20000); };
  server.stdout.on('data', keep);
  server.stderr.on('data', keep);
  const deadline = Date.now() + 30000;
  while (!log.includes('viewer at https://') && Date.now() < deadline && server.exitCode === null) await sleep(100);
  if (!check(log.includes(`viewer at https://127.0.0.1:${port}/`), 'the server serves https')) throw new Error('server not up');

  browser = await chromium.launch({
    executablePath: chromiumBin,
    headless: true,
    args: ['--no-sandbox', '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run',
      '--disable-extensions', '--disable-background-timer-throttling', '--disable-renderer-backgrounding',
      '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist',
      `--ignore-certificate-errors-spki-list=${spki}`],
  });
  const page = await browser.newPage({ viewport: { width: 800, height: 500 } });
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(e.message));
  const waitFor = async (predicate, ms = 30000) => {
    try { await page.waitForFunction(predicate, null, { timeout: ms, polling: 100 }); return true; } catch { return false; }
  };
  const response = await page.goto(`https://127.0.0.1:${port}/?stream=finger&lod=1`);
  const tls = await response?.securityDetails();
  check(response?.ok() && /^TLS 1\.[23]$/.test(tls?.protocol ?? ''), 'the page loads over https, TLS 1.2 or 1.3',
    `${tls?.protocol}, certificate ${tls?.subjectName}`);
  check(await waitFor(() => window.handcast.framesDecoded >= 20 && window.handcast.keyframesDecoded >= 1),
    'frames decode over the WebSocket (keyframe and updates)');
  const url = await page.evaluate(() => window.handcast.serverUrl);
  check(url === `wss://127.0.0.1:${port}/ws`, 'the page chose wss:// by itself', url);
  check(pageErrors.length === 0, 'no uncaught page errors', pageErrors.join('; '));
} catch (e) {
  check(false, 'https viewer test', e.message);
} finally {
  if (browser) await browser.close().catch(() => {});
  if (server) { server.kill('SIGTERM'); await sleep(300); if (server.exitCode === null) server.kill('SIGKILL'); }
}
if (failed) console.log(`--- server log (tail) ---\n${log.slice(-4000)}`);
console.log(`\n${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
