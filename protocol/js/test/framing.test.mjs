// The JavaScript stream reader: any split of the byte stream gives the same messages.
import { test } from 'node:test';
import assert from 'node:assert/strict';

import { MessageReader, encodeMessage, encodeFrameHeader, decodeMessage, ErrorCode, ProtocolError,
  MAX_FRAME_MESSAGE_BYTES, MAX_CONTROL_MESSAGE_BYTES } from '../handcast-protocol.mjs';
import { loadVectors, fromHex, toHex } from './vectors.mjs';

const messages = loadVectors('messages.json').map((v) => fromHex(v.hex));
const stream = new Uint8Array(messages.reduce((n, m) => n + m.length, 0));
messages.reduce((at, m) => { stream.set(m, at); return at + m.length; }, 0);

function readInChunks(bytes, nextSize, max = MAX_FRAME_MESSAGE_BYTES) {
  const reader = new MessageReader(max);
  const out = [];
  let largestBuffered = 0;
  for (let at = 0; at < bytes.length;) {
    const n = Math.min(nextSize(), bytes.length - at);
    out.push(...reader.push(bytes.slice(at, at + n)).map((m) => toHex(m)));
    largestBuffered = Math.max(largestBuffered, reader.bufferedBytes);
    at += n;
  }
  return { out, largestBuffered };
}

// A small deterministic generator (xorshift32), so failures repeat.
function sizes(seed, largest) {
  let x = seed;
  return () => { x ^= x << 13; x >>>= 0; x ^= x >>> 17; x ^= x << 5; x >>>= 0; return 1 + (x % largest); };
}

const expected = messages.map(toHex);

test('one read gives every message', () => {
  assert.deepEqual(readInChunks(stream, () => stream.length).out, expected);
});

test('one-byte reads give the same messages, holding at most one message', () => {
  const { out, largestBuffered } = readInChunks(stream, () => 1);
  assert.deepEqual(out, expected);
  assert.ok(largestBuffered <= Math.max(...messages.map((m) => m.length)));
});

test('random read sizes give the same messages', () => {
  for (let seed = 1; seed <= 200; seed++) {
    assert.deepEqual(readInChunks(stream, sizes(seed, seed % 2 ? 16 : 400)).out, expected, `seed ${seed}`);
  }
});

test('a large frame arrives in socket-sized reads', () => {
  const payload = new Uint8Array(3_000_000).map((_, i) => i * 7);
  const header = encodeFrameHeader({ stream_id: 1, sequence: 5n, lod: 0, keyframe: true, stretch: false, normals: false,
    capture_us: 1n, receipt_us: 2n, encode_done_us: 3n, dropped_since_last: 0, send_us: 4n }, payload.length);
  const ping = encodeMessage({ type: 'PING', send_us: 42n });
  const bytes = new Uint8Array(header.length + payload.length + ping.length);
  bytes.set(header); bytes.set(payload, header.length); bytes.set(ping, header.length + payload.length);
  const reader = new MessageReader();
  const out = [];
  for (let at = 0; at < bytes.length; at += 65536) out.push(...reader.push(bytes.subarray(at, at + 65536)));
  assert.equal(out.length, 2);
  const frame = decodeMessage(out[0]);
  assert.equal(frame.sequence, 5n);
  assert.equal(toHex(frame.payload.subarray(0, 16)), toHex(payload.subarray(0, 16)));
  assert.equal(frame.payload.length, payload.length);
  assert.equal(decodeMessage(out[1]).send_us, 42n);
});

test('an oversize length is refused at the eighth byte, and the error sticks', () => {
  const header = new Uint8Array([0xc8, 1, 0x23, 0, 0, 0, 0, 0]);
  new DataView(header.buffer).setUint32(4, MAX_FRAME_MESSAGE_BYTES - 8 + 1, true);
  const reader = new MessageReader();
  for (let i = 0; i < 7; i++) assert.deepEqual(reader.push(header.subarray(i, i + 1)), []);
  assert.throws(() => reader.push(header.subarray(7)), { code: ErrorCode.too_large, message: 'TCP stream: FRAME: 4194305 bytes, the limit is 4194304' });
  assert.throws(() => reader.push(encodeMessage({ type: 'PING', send_us: 1n })), ProtocolError);
});

test('a server-side reader refuses frames; foreign streams fail at their first header', () => {
  const frame = encodeFrameHeader({ stream_id: 1, sequence: 0n, lod: 0, keyframe: false, stretch: false, normals: false,
    capture_us: 0n, receipt_us: 0n, encode_done_us: 0n, dropped_since_last: 0, send_us: 0n }, 100000);
  assert.throws(() => new MessageReader(MAX_CONTROL_MESSAGE_BYTES).push(frame), { code: ErrorCode.too_large });
  const http = new TextEncoder().encode('GET /ws HTTP/1.1\r\nHost: x\r\n\r\n');
  assert.throws(() => readInChunks(http, () => 3), { code: ErrorCode.malformed });
});

test('a header-only message is delivered when its header completes', () => {
  const status = encodeMessage({ type: 'STATUS', text: '' });
  assert.equal(status.length, 8);
  assert.deepEqual(readInChunks(status, () => 1).out, [toHex(status)]);
});
