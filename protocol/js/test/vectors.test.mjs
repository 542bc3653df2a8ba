// The JavaScript codec against the golden bytes of protocol/vectors/ (PROTOCOL.md section 12).
import { test } from 'node:test';
import assert from 'node:assert/strict';

import { decodeMessage, encodeMessage, MessageType, ProtocolError, errorCodeName } from '../handcast-protocol.mjs';
import { loadVectors, fromHex, toHex, expectedMessage } from './vectors.mjs';

const valid = loadVectors('messages.json');
const invalid = loadVectors('invalid.json');

test('there are vectors for every message type and sample format', () => {
  assert.ok(valid.length >= 30);
  assert.ok(invalid.length >= 50);
  const types = new Set(valid.map((v) => v.message.type));
  assert.deepEqual([...types].sort(), Object.keys(MessageType).sort());
  const formats = new Set(valid.filter((v) => v.message.type === 'PUBLISH_SAMPLE').map((v) => v.message.format));
  assert.deepEqual([...formats].sort(), ['angles', 'joint_poses', 'json', 'leap']);
});

test('every vector encodes to its exact bytes', () => {
  for (const v of valid) assert.equal(toHex(encodeMessage(expectedMessage(v.message))), v.hex, v.name);
});

test('every vector decodes to its message', () => {
  for (const v of valid) assert.deepStrictEqual(decodeMessage(fromHex(v.hex)), expectedMessage(v.message), v.name);
});

test('decoding takes an ArrayBuffer, a Uint8Array at an offset, or a node Buffer', () => {
  for (const v of valid) {
    const bytes = fromHex(v.hex);
    const padded = new Uint8Array(bytes.length + 3);
    padded.set(bytes, 3);
    const expected = expectedMessage(v.message);
    assert.deepStrictEqual(decodeMessage(bytes.slice().buffer), expected, v.name);
    assert.deepStrictEqual(decodeMessage(padded.subarray(3)), expected, v.name);
    assert.deepStrictEqual(decodeMessage(Buffer.from(bytes)), expected, v.name);
  }
});

test('every invalid vector is refused with its code', () => {
  for (const v of invalid) {
    assert.throws(() => decodeMessage(fromHex(v.hex)), (e) => {
      assert.ok(e instanceof ProtocolError, `${v.name}: ${e}`);
      assert.equal(e.code, v.code, `${v.name} (${v.why}): ${e.message}`);
      assert.equal(e.codeName, v.error);
      assert.equal(errorCodeName(e.code), v.error);
      return true;
    }, v.name);
  }
});

test('every cut of a valid message is refused as malformed', () => {
  for (const v of valid) {
    const bytes = fromHex(v.hex);
    for (let n = 0; n < bytes.length; n++) {
      assert.throws(() => decodeMessage(bytes.subarray(0, n)), (e) => e instanceof ProtocolError && e.code === 1, `${v.name} cut at ${n}`);
    }
  }
});

// A cut whose header is patched to the cut length reaches the field decoders with every
// shortfall: refused, or decoded to a message that re-encodes to exactly those bytes.
test('every cut with a consistent header is refused or canonical', () => {
  for (const v of valid) {
    const bytes = fromHex(v.hex);
    for (let n = 8; n < bytes.length; n++) {
      const cut = bytes.slice(0, n);
      new DataView(cut.buffer).setUint32(4, n - 8, true);
      let m;
      try { m = decodeMessage(cut); } catch (e) { assert.ok(e instanceof ProtocolError, `${v.name} cut at ${n}: ${e}`); continue; }
      assert.equal(toHex(encodeMessage(m)), toHex(cut), `${v.name} cut at ${n}`);
    }
  }
});

test('every one-byte change is refused or canonical', () => {
  for (const v of valid) {
    const bytes = fromHex(v.hex);
    for (let i = 0; i < bytes.length; i++) {
      for (const x of [0x01, 0x80, 0xff]) {
        const changed = bytes.slice();
        changed[i] ^= x;
        let m;
        try { m = decodeMessage(changed); } catch (e) { assert.ok(e instanceof ProtocolError, `${v.name} byte ${i}: ${e}`); continue; }
        assert.equal(toHex(encodeMessage(m)), toHex(changed), `${v.name} byte ${i} ^ ${x}`);
      }
    }
  }
});
