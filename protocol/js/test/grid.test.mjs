// The grid arithmetic of integer per-frame updates (keyframeQuantised, applyDeltaFromKeyframe)
// against the C++ codec: protocol/vectors/grid-delta.json holds a keyframe and three
// from_keyframe updates as the C++ decoder reconstructs them, with Draco's own integers (the
// keyframe's quantised attributes and each update's int32 attribute), made by
// tests/unit/codec/grid_fixture_test.cpp. npm draco3d is not installed here, so the Draco
// payloads themselves are not decoded in node: the integers stand for what DRACOLoader returns.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

import { keyframeQuantised, applyDeltaFromKeyframe, decodeMessage, encodeMessage } from '../handcast-protocol.mjs';

const fixture = JSON.parse(readFileSync(
  join(dirname(fileURLToPath(import.meta.url)), '..', '..', 'vectors', 'grid-delta.json'), 'utf8'));
const floats = (bits) => new Float32Array(new Uint32Array(bits).buffer);
const bitsOf = (f) => Array.from(new Uint32Array(Float32Array.from(f).buffer));

// The grid as a client has it: from the stream record (decoded, so binary32 values).
function gridFromRecord() {
  const g = fixture.grid;
  const record = {
    stream_id: 1, name: 'sheet', rig: '', kind: 'live', state: 'playing', has_stretch: true,
    publisher_present: true, recording: false, vertex_counts: [fixture.vertex_count],
    grid_origin_m: Array.from(floats(g.grid_origin_m_bits)), grid_range_m: floats(g.grid_range_m_bits)[0],
    position_bits: g.position_bits, compression_bits: g.compression_bits, delta_format: g.delta_format,
  };
  return decodeMessage(encodeMessage({ type: 'STREAM_ADVERTISE', stream: record })).stream;
}

test('keyframeQuantised gives Draco\'s own integers of the keyframe', () => {
  const grid = gridFromRecord();
  const k = fixture.keyframe;
  const q = keyframeQuantised(floats(k.positions_bits), grid, floats(k.compression_bits));
  assert.ok(q instanceof Int32Array);
  assert.equal(q.length, 4 * fixture.vertex_count);
  assert.deepEqual(Array.from(q), k.draco_q);
  const q3 = keyframeQuantised(floats(k.positions_bits), grid);
  assert.equal(q3.length, 3 * fixture.vertex_count);
  assert.deepEqual(Array.from(q3), k.draco_q.filter((_, i) => i % 4 !== 3));
});

test('applyDeltaFromKeyframe reconstructs the C++ decoder\'s positions and stretch bit for bit', () => {
  const grid = gridFromRecord();
  const k = fixture.keyframe;
  const q = keyframeQuantised(floats(k.positions_bits), grid, floats(k.compression_bits));
  const before = Array.from(q);
  const positions = floats(k.positions_bits).slice();
  const stretch = new Float32Array(fixture.vertex_count);
  for (const [i, d] of fixture.deltas.entries()) {
    const out = applyDeltaFromKeyframe(q, Int32Array.from(d.delta), grid, positions, stretch);
    assert.equal(out, positions);
    assert.deepEqual(bitsOf(positions), d.positions_bits, `update ${i + 1}: positions`);
    assert.deepEqual(bitsOf(stretch), d.compression_bits, `update ${i + 1}: stretch`);
  }
  assert.deepEqual(Array.from(q), before, 'the keyframe integers are not modified');
  // Every update applies to the keyframe alone: the second one straight after the keyframe.
  const again = new Float32Array(positions.length);
  applyDeltaFromKeyframe(q, Int32Array.from(fixture.deltas[1].delta), grid, again);
  assert.deepEqual(bitsOf(again), fixture.deltas[1].positions_bits);
});

test('a zero update gives the keyframe back; wrong sizes and grids are refused', () => {
  const grid = gridFromRecord();
  const k = fixture.keyframe;
  const kp = floats(k.positions_bits);
  const q = keyframeQuantised(kp, grid);
  const out = new Float32Array(kp.length);
  applyDeltaFromKeyframe(q, new Int32Array(q.length), grid, out);
  assert.deepEqual(bitsOf(out), k.positions_bits);
  assert.throws(() => applyDeltaFromKeyframe(q, new Int32Array(q.length + 3), grid, out), /delta: /);
  assert.throws(() => applyDeltaFromKeyframe(q, new Int32Array(q.length), grid, new Float32Array(out.length + 3)),
    /keyframeQ: /);
  assert.throws(() => keyframeQuantised(new Float32Array(4), grid), /positions: /);
  assert.throws(() => keyframeQuantised(kp, grid, new Float32Array(2)), /compression: /);
  assert.throws(() => keyframeQuantised(kp, { ...grid, position_bits: 25 }), /position_bits/);
  assert.throws(() => keyframeQuantised(kp, { ...grid, grid_range_m: 0 }), /grid_range_m/);
  assert.throws(() => keyframeQuantised(kp, { ...grid, grid_origin_m: [0, NaN, 0] }), /grid_origin_m/);
});
