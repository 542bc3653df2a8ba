// Meshopt updates (PROTOCOL.md section 5) in JavaScript against the C++ codec:
// protocol/vectors/meshopt-update.json holds a keyframe and meshopt updates as the C++ encoder
// wrote them and the C++ decoder applied them (tests/unit/codec/grid_fixture_test.cpp). Decoded
// here with npm meshoptimizer's decoder and MeshoptUpdateDecoder, bit for bit; plus a fuzz loop
// (mutated payloads: an error or a frame, never a crash, a refused one changes nothing).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { MeshoptDecoder } from 'meshoptimizer';

import { MeshoptUpdateDecoder, decodeMessage, encodeMessage, meshoptFetchOrder } from '../handcast-protocol.mjs';

const fixture = JSON.parse(readFileSync(
  join(dirname(fileURLToPath(import.meta.url)), '..', '..', 'vectors', 'meshopt-update.json'), 'utf8'));
const floats = (bits) => new Float32Array(new Uint32Array(bits).buffer);
const bitsOf = (f) => Array.from(new Uint32Array(Float32Array.from(f).buffer));
const hex = (s) => Uint8Array.from(s.match(/../g).map((b) => parseInt(b, 16)));

function gridFromRecord() {
  const g = fixture.grid;
  const record = {
    stream_id: 1, name: 'sheet', rig: '', kind: 'live', state: 'playing', has_stretch: true,
    publisher_present: true, recording: false, vertex_counts: [fixture.vertex_count],
    grid_origin_m: Array.from(floats(g.grid_origin_m_bits)), grid_range_m: floats(g.grid_range_m_bits)[0],
    position_bits: g.position_bits, compression_bits: g.compression_bits, delta_format: 'from_keyframe',
  };
  return decodeMessage(encodeMessage({ type: 'STREAM_ADVERTISE', stream: record })).stream;
}

async function holdingKeyframe() {
  await MeshoptDecoder.ready;
  const d = new MeshoptUpdateDecoder(MeshoptDecoder.decodeVertexBuffer, gridFromRecord());
  const k = fixture.keyframe;
  d.keyframe(k.sequence, floats(k.positions_bits), floats(k.compression_bits), Uint32Array.from(k.index));
  return d;
}

test('the fetch order is first use, then the unused vertices', () => {
  assert.deepEqual(Array.from(meshoptFetchOrder([4, 2, 0, 0, 2, 5], 7)), [4, 2, 0, 5, 1, 3, 6]);
});

test('meshopt updates decode to the C++ decoder\'s positions and stretch bit for bit', async () => {
  const every = await holdingKeyframe();
  const skipping = await holdingKeyframe();
  for (const u of fixture.updates) {
    // The skipping viewer gets frame 2, skips 3, and gets 4 against the keyframe.
    const viewers = u.viewer !== 'every frame' ? [skipping] : u.sequence === 2 ? [every, skipping] : [every];
    for (const d of viewers) {
      const out = d.apply(u.sequence, hex(u.payload_hex));
      assert.deepEqual(bitsOf(out.positions), u.positions_bits, `${u.viewer} ${u.sequence}: positions`);
      assert.deepEqual(bitsOf(out.stretch), u.compression_bits, `${u.viewer} ${u.sequence}: stretch`);
    }
  }
});

test('a payload that does not fit what the viewer holds is refused and not applied', async () => {
  const d = await holdingKeyframe();
  d.apply(2, hex(fixture.updates[0].payload_hex));
  const before = bitsOf(d.positions);
  for (const r of fixture.refused_after_2) {
    assert.throws(() => d.apply(r.sequence, hex(r.payload_hex)), (e) => e.message.includes(r.why), r.why);
    assert.deepEqual(bitsOf(d.positions), before);
  }
  const cut = hex(fixture.updates[3].payload_hex).subarray(0, 30);
  assert.throws(() => d.apply(4, cut));
  assert.deepEqual(bitsOf(d.positions), before);
  assert.throws(() => d.apply(4, hex(fixture.updates[3].payload_hex).subarray(0, 10)), /header needs 18/);
});

test('fuzz: mutated meshopt updates give an error or a frame, never a crash', async () => {
  const d = await holdingKeyframe();
  d.apply(2, hex(fixture.updates[0].payload_hex));
  let seed = 12345;
  const rand = () => ((seed = (seed * 1103515245 + 12345) >>> 0) / 2 ** 32);
  const seeds = fixture.updates.map((u) => hex(u.payload_hex));
  for (let i = 0; i < 3000; i++) {
    const base = seeds[i % seeds.length];
    const p = base.slice(0, Math.max(1, Math.floor(base.length * (0.5 + rand()))));
    const flips = 1 + Math.floor(rand() * 8);
    for (let f = 0; f < flips; f++) p[Math.floor(rand() * p.length)] = Math.floor(rand() * 256);
    if (rand() < 0.5) p.set(base.subarray(0, 18));  // keep the header: reach the vertex codec
    const before = bitsOf(d.positions);
    try {
      const out = d.apply(3, p);
      assert.equal(out.positions.length, 3 * fixture.vertex_count);
      d.apply(2, hex(fixture.updates[0].payload_hex));  // frame 2 is against the keyframe: applies
    } catch (e) {
      assert.ok(e instanceof Error);
      assert.deepEqual(bitsOf(d.positions), before, 'a refused update changes nothing');
    }
  }
});
