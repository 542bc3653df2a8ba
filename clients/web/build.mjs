// Builds the browser viewer into clients/web/dist, the folder handcast-server serves at `/`
// (static_root, server/app/server_config.h): one ES module bundle (the viewer, three.js and the
// protocol codec), the page and its style sheet, and the Draco decoder of npm draco3d (its
// wasm and the Emscripten wrapper, which three's DRACOLoader runs in a worker). Nothing is
// fetched from outside the machine at run time.
//
//   npm run build:web            (node clients/web/build.mjs)
import * as esbuild from 'esbuild';
import { copyFile, mkdir, readdir, rm, stat } from 'node:fs/promises';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const root = resolve(here, '../..');
const dist = join(here, 'dist');
const draco = join(root, 'node_modules/draco3d');

await rm(dist, { recursive: true, force: true });
await mkdir(join(dist, 'draco'), { recursive: true });

await esbuild.build({
  entryPoints: [join(here, 'src/main.js')],
  bundle: true,
  format: 'esm',
  minify: true,
  sourcemap: 'linked',
  target: ['chrome109', 'firefox115', 'safari16'],
  outfile: join(dist, 'viewer.js'),
  legalComments: 'linked',
  logLevel: 'warning',
});
await copyFile(join(here, 'src/index.html'), join(dist, 'index.html'));
await copyFile(join(here, 'src/style.css'), join(dist, 'style.css'));
// DRACOLoader.setDecoderPath(dir) loads dir/draco_wasm_wrapper.js and dir/draco_decoder.wasm.
// draco3d's wrapper runs in a browser worker as well as in node (it tests for each).
await copyFile(join(draco, 'draco_decoder_nodejs.js'), join(dist, 'draco/draco_wasm_wrapper.js'));
await copyFile(join(draco, 'draco_decoder.wasm'), join(dist, 'draco/draco_decoder.wasm'));

let total = 0;
const lines = [];
for (const dir of ['', 'draco']) {
  for (const name of await readdir(join(dist, dir))) {
    const s = await stat(join(dist, dir, name));
    if (!s.isFile()) continue;
    if (!name.endsWith('.map') && !name.endsWith('.txt')) total += s.size;
    lines.push(`  ${join(dir, name).padEnd(32)} ${(s.size / 1024).toFixed(1).padStart(8)} KiB`);
  }
}
console.log(`web viewer built into ${dist}:\n${lines.join('\n')}\n  served total (without maps): ${(total / 1024).toFixed(1)} KiB`);
