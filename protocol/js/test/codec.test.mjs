// The JavaScript codec beyond the vectors: the per-viewer FRAME header, u64 handling, text rules,
// clock sync, and that the module stands alone.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';

import {
  SubscribeOption, decodeMessage, encodeMessage, encodeFrameHeader, setFrameViewerFields, decodeHeader, clockSample, nowUs, ProtocolError,
  ErrorCode, FRAME_HEADER_BYTES, MAX_FRAME_PAYLOAD_BYTES, MAX_FRAME_MESSAGE_BYTES, MAX_ERROR_TEXT_BYTES,
  MAX_CONTROL_MESSAGE_BYTES, MAX_LODS, MessageType, Capability, FRAME_ROOT_BYTES, splitFramePayload,
} from '../handcast-protocol.mjs';
import { toHex } from './vectors.mjs';

const T0 = 1700000000000000n;
const frameFields = {
  stream_id: 3, sequence: 123456789012345n, lod: 2, keyframe: true, stretch: false, normals: true,
  capture_us: T0, receipt_us: T0 + 800n, encode_done_us: T0 + 1700n, dropped_since_last: 2, send_us: T0 + 1800n,
};

test('a FRAME header in front of a shared payload is the whole message', () => {
  const payload = new Uint8Array([0x44, 0x52, 0x41, 0x43, 0x4f, 2, 2, 1, 1, 0, 0, 0]);
  const header = encodeFrameHeader(frameFields, payload.length);
  assert.equal(header.length, FRAME_HEADER_BYTES);
  const whole = encodeMessage({ type: 'FRAME', ...frameFields, payload });
  assert.equal(toHex(header) + toHex(payload), toHex(whole));
  const decoded = decodeMessage(whole);
  assert.equal(decoded.payload.buffer, whole.buffer, 'the payload is a view of the input');
  assert.equal(decoded.payload.byteOffset, FRAME_HEADER_BYTES);
});

test('viewers of one encoded frame differ only in the last 12 header bytes', () => {
  const a = encodeFrameHeader(frameFields, 1000);
  const b = encodeFrameHeader({ ...frameFields, dropped_since_last: 40, send_us: frameFields.send_us + 999n }, 1000);
  assert.equal(toHex(a.subarray(0, 45)), toHex(b.subarray(0, 45)));
  assert.notEqual(toHex(a.subarray(45)), toHex(b.subarray(45)));
});

test('a copy of the shared header takes the viewer fields', () => {
  const copy = encodeFrameHeader(frameFields, 500);
  setFrameViewerFields(copy, 7, frameFields.send_us + 12345n);
  const expected = encodeFrameHeader({ ...frameFields, dropped_since_last: 7, send_us: frameFields.send_us + 12345n }, 500);
  assert.equal(toHex(copy), toHex(expected));
});

test('the largest frame decodes; one byte more is too_large', () => {
  const payload = new Uint8Array(MAX_FRAME_PAYLOAD_BYTES).fill(7);
  const bytes = encodeMessage({ type: 'FRAME', ...frameFields, payload });
  assert.equal(bytes.length, MAX_FRAME_MESSAGE_BYTES);
  assert.equal(decodeMessage(bytes).payload.length, MAX_FRAME_PAYLOAD_BYTES);
  const over = encodeMessage({ type: 'FRAME', ...frameFields, payload: new Uint8Array(MAX_FRAME_PAYLOAD_BYTES + 1) });
  assert.throws(() => decodeMessage(over), { code: ErrorCode.too_large, message: 'FRAME: 4194305 bytes, the limit is 4194304' });
  assert.throws(() => encodeFrameHeader(frameFields, MAX_FRAME_PAYLOAD_BYTES + 1), RangeError);
});

test('a receiver may lower the header limit', () => {
  const bytes = encodeMessage({ type: 'FRAME', ...frameFields, payload: new Uint8Array(MAX_CONTROL_MESSAGE_BYTES) });
  assert.equal(decodeHeader(bytes).message_bytes, MAX_CONTROL_MESSAGE_BYTES + FRAME_HEADER_BYTES);
  assert.throws(() => decodeHeader(bytes, MAX_CONTROL_MESSAGE_BYTES), { code: ErrorCode.too_large });
});

test('u64 fields take BigInt or safe Numbers, and decode as BigInt', () => {
  const a = encodeMessage({ type: 'PING', send_us: 1700000000000000 });
  const b = encodeMessage({ type: 'PING', send_us: 1700000000000000n });
  assert.equal(toHex(a), toHex(b));
  assert.equal(decodeMessage(a).send_us, 1700000000000000n);
  assert.throws(() => encodeMessage({ type: 'PING', send_us: 2 ** 60 }), RangeError);
  assert.throws(() => encodeMessage({ type: 'PING', send_us: -1n }), RangeError);
  assert.throws(() => encodeMessage({ type: 'PING', send_us: 2n ** 64n }), RangeError);
  const max = encodeMessage({ type: 'WELCOME', protocol_version: 1, roles: 1, session_id: 2n ** 64n - 1n, capabilities: 0, server_time_us: 0 });
  assert.equal(decodeMessage(max).session_id, 18446744073709551615n);
});

test('values without an encoding throw; values over protocol limits are left to the peer', () => {
  assert.throws(() => encodeMessage({ type: 'NOPE' }), TypeError);
  assert.throws(() => encodeMessage({ type: 'PLAYBACK_CONTROL', stream_id: 1, action: 'rewind', value: 0 }), TypeError);
  assert.throws(() => encodeMessage({ type: 'UNSUBSCRIBE', stream_id: -1 }), RangeError);
  assert.throws(() => encodeMessage({ type: 'SUBSCRIBE', stream_id: 0, stream_name: 'hand', lod: 256, want_stretch: false, want_normals: false }), RangeError);
  const long = encodeMessage({ type: 'SUBSCRIBE', stream_id: 0, stream_name: 'n'.repeat(129), lod: 0, want_stretch: false, want_normals: false });
  assert.throws(() => decodeMessage(long), { code: ErrorCode.malformed, message: 'SUBSCRIBE.stream_name: 129 bytes, the limit is 128' });
  const nan = encodeMessage({ type: 'PUBLISH_SAMPLE', stream_id: 2, stream_name: '', format: 'angles', capture_us: 0,
    joints: [{ index: 0, angles_rad: [0, 0, 0] }, { index: 1, angles_rad: [0, NaN, 0] }], root: null });
  assert.throws(() => decodeMessage(nan), { code: ErrorCode.bad_sample, message: 'PUBLISH_SAMPLE.joints[1].angles_rad[1]: not a finite number' });
});

test('ERROR text is cut at a code point; other text keeps every byte, a BOM too', () => {
  const text = 'a'.repeat(MAX_ERROR_TEXT_BYTES - 1) + 'é';
  const m = decodeMessage(encodeMessage({ type: 'ERROR', closing: false, code: 5, related_type: 0x40, stream_id: 2, text }));
  assert.equal(m.text, 'a'.repeat(MAX_ERROR_TEXT_BYTES - 1));
  const bom = '\uFEFF{"t":0}';
  const sample = encodeMessage({ type: 'PUBLISH_SAMPLE', stream_id: 1, stream_name: '', format: 'json', capture_us: 0, text: bom });
  assert.equal(decodeMessage(sample).text, bom);
  const status = encodeMessage({ type: 'STATUS', text: '✋ 👋' });
  assert.equal(decodeMessage(status).text, '✋ 👋');
});

test('header failures say what was expected', () => {
  const http = new TextEncoder().encode('GET /ws HTTP/1.1\r\n');
  assert.throws(() => decodeMessage(http), (e) => e instanceof ProtocolError && e.code === 1 &&
    e.message === 'header.magic: 0x47, expected 0xc8 (not a handcast message)');
  const v2 = encodeMessage({ type: 'PING', send_us: 1 });
  v2[1] = 2;
  assert.throws(() => decodeMessage(v2), { code: ErrorCode.unsupported_version, codeName: 'unsupported_version' });
});

test('round trip and clock offset from one PING/PONG', () => {
  // The answerer's clock is 5000 µs ahead; 100 µs each way; 30 µs to answer.
  assert.deepEqual(clockSample({ ping_send_us: 1000n, receive_us: 6100n, send_us: 6130n }, 1230n), { rtt_us: 200, offset_us: 5000 });
  // 7000 µs behind, real timestamps.
  assert.deepEqual(clockSample({ ping_send_us: T0, receive_us: T0 + 50n - 7000n, send_us: T0 + 60n - 7000n }, T0 + 110n),
    { rtt_us: 100, offset_us: -7000 });
  const now = nowUs();
  assert.equal(typeof now, 'bigint');
  assert.ok(now > T0);
});

test('the module has no imports (browser and node alike)', () => {
  const source = readFileSync(new URL('../handcast-protocol.mjs', import.meta.url), 'utf8');
  assert.doesNotMatch(source, /^\s*import\s/m);
  assert.doesNotMatch(source, /\brequire\(/);
});

test('FRAME_ACK: 37 bytes at the documented offsets, 39 with flag counted, fields checked', () => {
  const ack = { type: 'FRAME_ACK', stream_id: 7, sequence: 1000n, lod: 1, bytes: 61, decode_us: 850, send_us: T0 + 2400n, frames: 0 };
  const bytes = encodeMessage(ack);
  assert.equal(bytes.length, 37);
  assert.equal(toHex(bytes.subarray(0, 8)), 'c80124001d000000');
  const view = new DataView(bytes.buffer);
  assert.equal(view.getUint32(8, true), 7);
  assert.equal(view.getBigUint64(12, true), 1000n);
  assert.equal(bytes[20], 1);
  assert.equal(view.getUint32(21, true), 61);
  assert.equal(view.getUint32(25, true), 850);
  assert.equal(view.getBigUint64(29, true), T0 + 2400n);
  assert.deepStrictEqual(decodeMessage(bytes), ack);
  assert.equal(MessageType.FRAME_ACK, 0x24);
  // u64 fields take Numbers too, and decode as BigInt.
  assert.equal(toHex(encodeMessage({ ...ack, sequence: 1000, send_us: Number(T0 + 2400n) })), toHex(bytes));
  const refused = (m, message) => assert.throws(() => decodeMessage(encodeMessage(m)), { code: ErrorCode.malformed, message });
  refused({ ...ack, stream_id: 0 }, 'FRAME_ACK.stream_id: 0; stream ids start at 1');
  refused({ ...ack, sequence: 0n }, 'FRAME_ACK.sequence: 0; FRAME sequences start at 1');
  refused({ ...ack, lod: MAX_LODS }, 'FRAME_ACK.lod: 8, expected 0..7');
  assert.equal(decodeMessage(encodeMessage({ ...ack, lod: MAX_LODS - 1 })).lod, 7);
  // Flag counted (bit 0): a u16 `frames` after send_us.
  const counted = encodeMessage({ ...ack, frames: 4 });
  assert.equal(counted.length, 39);
  assert.equal(counted[3], 0x01);
  assert.equal(new DataView(counted.buffer).getUint16(37, true), 4);
  assert.deepStrictEqual(decodeMessage(counted), { ...ack, frames: 4 });
  const flagged = bytes.slice();
  flagged[3] = 1;
  assert.throws(() => decodeMessage(flagged), { code: ErrorCode.malformed, message: /FRAME_ACK\.frames: truncated/ });
  const zero = counted.slice();
  zero[37] = 0;
  assert.throws(() => decodeMessage(zero), { code: ErrorCode.malformed, message: 'FRAME_ACK.frames: 0; a counted FRAME_ACK covers at least the FRAME it names' });
  const bit1 = bytes.slice();
  bit1[3] = 2;
  assert.throws(() => decodeMessage(bit1), { code: ErrorCode.malformed, message: 'FRAME_ACK.flags: 0x02: bits 0x02 are not defined' });
  const longer = new Uint8Array(38);
  longer.set(bytes);
  longer[4] = 30;
  assert.throws(() => decodeMessage(longer), { code: ErrorCode.malformed, message: 'FRAME_ACK.payload: 1 bytes after the last field' });
  assert.throws(() => encodeMessage({ ...ack, bytes: 2 ** 32 }), RangeError);
});

test('FRAME flag ack is bit 4, decoded as ack; bit 5 is undefined', () => {
  const frame = { type: 'FRAME', keyframe: false, stretch: false, normals: false, root: false, ack: true, stream_id: 7,
    sequence: 9n, lod: 1, capture_us: 1n, receipt_us: 2n, encode_done_us: 3n, dropped_since_last: 0, send_us: 4n,
    payload: new Uint8Array([1, 2, 3]) };
  const bytes = encodeMessage(frame);
  assert.equal(bytes[3], 0x10);
  assert.deepStrictEqual(decodeMessage(bytes), frame);
  assert.equal(decodeMessage(encodeMessage({ ...frame, ack: false })).ack, false);
  const bit5 = bytes.slice();
  bit5[3] = 0x30;
  assert.throws(() => decodeMessage(bit5), { code: ErrorCode.malformed, message: 'FRAME.flags: 0x30: bits 0x20 are not defined' });
});

test('SUBSCRIBE.auto_lod is flag bit 2; with it any lod up to 255 is on the wire', () => {
  const sub = { type: 'SUBSCRIBE', stream_id: 1, stream_name: '', lod: 255, want_stretch: true, want_normals: false, auto_lod: true, options: 0 };
  const bytes = encodeMessage(sub);
  assert.equal(bytes[3], 0x05);
  assert.deepStrictEqual(decodeMessage(bytes), sub);
  const plain = decodeMessage(encodeMessage({ ...sub, lod: 2, auto_lod: false }));
  assert.equal(plain.auto_lod, false);
  assert.equal(encodeMessage({ ...sub, auto_lod: false })[3], 0x01);
  const bit4 = bytes.slice();
  bit4[3] = 0x15;
  assert.throws(() => decodeMessage(bit4), { code: ErrorCode.malformed, message: 'SUBSCRIBE.flags: 0x15: bits 0x10 are not defined' });
});

test('SUBSCRIBE.options is flag bit 3 and a u32 after lod, never 0; the stream record\'s is flag bit 4', () => {
  assert.equal(SubscribeOption.no_wrinkles, 1);
  const sub = { type: 'SUBSCRIBE', stream_id: 0, stream_name: 'hand', lod: 1, want_stretch: true, want_normals: false, auto_lod: false, options: SubscribeOption.no_wrinkles };
  const bytes = encodeMessage(sub);
  assert.equal(bytes[3], 0x09);
  assert.equal(bytes.length, encodeMessage({ ...sub, options: 0 }).length + 4);
  assert.deepStrictEqual(decodeMessage(bytes), sub);
  assert.equal(encodeMessage({ ...sub, options: 0 })[3], 0x01);
  const zero = bytes.slice();
  zero.set([0, 0, 0, 0], bytes.length - 4);
  assert.throws(() => decodeMessage(zero), { code: ErrorCode.malformed, message: /SUBSCRIBE\.options: 0 with its flag set/ });
  const unknown = decodeMessage(encodeMessage({ ...sub, options: 0x80000001 }));
  assert.equal(unknown.options, 0x80000001, 'the codec keeps bits it does not know; the server refuses them');
});

test('capability bits: frame_ack 0x400, auto_lod 0x800, root_frames 0x1000, sparse_acks 0x2000 and meshopt_updates 0x4000, all distinct', () => {
  assert.equal(Capability.frame_ack, 0x0400);
  assert.equal(Capability.auto_lod, 0x0800);
  assert.equal(Capability.root_frames, 0x1000);
  assert.equal(Capability.sparse_acks, 0x2000);
  assert.equal(Capability.meshopt_updates, 0x4000);
  const bits = Object.values(Capability);
  assert.equal(bits.reduce((a, b) => a | b, 0), 0x7fff);
  assert.equal(new Set(bits).size, bits.length);
  const hello = encodeMessage({ type: 'HELLO', protocol_version: 1, roles: 1,
    capabilities: Capability.delta_frames | Capability.frame_ack | Capability.auto_lod, token: '', client_name: 'v' });
  assert.equal(decodeMessage(hello).capabilities, 0x0c01);
});

test('a root frame: the root is split from the Draco bytes, and a short or non-finite root is malformed', () => {
  const root = new Uint8Array(FRAME_ROOT_BYTES + 3);
  const v = new DataView(root.buffer);
  [0.15, 1.25, -0.35, 0, 0.6, 0, 0.8].forEach((x, i) => v.setFloat32(4 * i, x, true));
  root.set([1, 2, 3], FRAME_ROOT_BYTES);
  const frame = { type: 'FRAME', keyframe: true, stretch: false, normals: false, root: true, stream_id: 3, sequence: 1n, lod: 0,
    capture_us: 1n, receipt_us: 2n, encode_done_us: 3n, dropped_since_last: 0, send_us: 4n, payload: root };
  const bytes = encodeMessage(frame);
  assert.equal(bytes[3], 0x09);
  const m = decodeMessage(bytes);
  assert.equal(m.root, true);
  const { root: r, draco } = splitFramePayload(m);
  assert.deepEqual(r.position_m, [0.15, 1.25, -0.35].map(Math.fround));
  assert.deepEqual(r.rotation, [0, 0.6, 0, 0.8].map(Math.fround));
  assert.deepEqual([...draco], [1, 2, 3]);
  assert.equal(splitFramePayload({ ...m, root: false }).draco.length, FRAME_ROOT_BYTES + 3);
  assert.throws(() => decodeMessage(encodeMessage({ ...frame, payload: root.subarray(0, 27) })), { code: ErrorCode.malformed, message: /FRAME.root: flag root with a payload of 27 bytes/ });
  const nan = root.slice();
  new DataView(nan.buffer).setFloat32(16, NaN, true);
  assert.throws(() => decodeMessage(encodeMessage({ ...frame, payload: nan })), { code: ErrorCode.malformed, message: /FRAME.root.rotation\[1\]: not a finite number/ });
});
