// Writes protocol/vectors/messages.json and invalid.json from the tables of PROTOCOL.md.
//
//   node protocol/vectors/generate.mjs          rewrite both files
//   node protocol/vectors/generate.mjs --check  exit 1 if the files differ from what it writes
//
// This is a third encoder, written from the document and sharing no code with either codec, so
// that the codecs are checked against the bytes (the golden truth, committed), not against each
// other. Regenerating must not change an existing vector: add vectors at the end of a group.
import { readFileSync, writeFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));

// --- a byte writer, little-endian -------------------------------------------------------
class Bytes {
  constructor() { this.b = []; }
  u8(v) { this.b.push(v & 0xff); return this; }
  u16(v) { return this.u8(v).u8(v >> 8); }
  u32(v) { for (let i = 0; i < 4; i++) this.u8(Math.floor(v / 2 ** (8 * i))); return this; }
  u64(s) { let v = BigInt(s); for (let i = 0; i < 8; i++) { this.u8(Number(v & 0xffn)); v >>= 8n; } return this; }
  f32(v) { const d = new DataView(new ArrayBuffer(4)); d.setFloat32(0, v, true); return this.raw([...new Uint8Array(d.buffer)]); }
  f64(v) { const d = new DataView(new ArrayBuffer(8)); d.setFloat64(0, v, true); return this.raw([...new Uint8Array(d.buffer)]); }
  raw(a) { for (const x of a) this.u8(x); return this; }
  utf8(s) { return this.raw(Buffer.from(s, 'utf8')); }
  str(s) { const u = Buffer.from(s, 'utf8'); return this.u16(u.length).raw(u); }
  hex(h) { return this.raw(Buffer.from(h, 'hex')); }
}

const TYPES = {
  HELLO: 0x01, WELCOME: 0x02, ERROR: 0x03, PING: 0x04, PONG: 0x05, STATUS: 0x06,
  STREAM_LIST: 0x10, STREAM_ADVERTISE: 0x11, STREAM_REMOVED: 0x12,
  SUBSCRIBE: 0x20, UNSUBSCRIBE: 0x21, KEYFRAME_REQUEST: 0x22, FRAME: 0x23, FRAME_ACK: 0x24,
  PLAYBACK_CONTROL: 0x30, PLAYBACK_STATE: 0x31, RECORD_CONTROL: 0x32, PUBLISH_SAMPLE: 0x40,
};
const KIND = { live: 1, replay: 2 };
const STATE = { playing: 1, paused: 2, publisher_gone: 3, ended: 4, waiting: 5 };
const ACTION = { play: 1, pause: 2, seek: 3, speed: 4, loop: 5 };
const RECORD = { start: 1, stop: 2 };
const FORMAT = { json: 1, angles: 2, joint_poses: 3, leap: 4 };
const DELTA_FORMAT = { positions: 1, from_previous: 2, from_keyframe: 3 };
const bits = (...flags) => flags.reduce((acc, f, i) => acc | (f ? 1 << i : 0), 0);

function streamRecord(w, s) {
  w.u32(s.stream_id).u8(bits(s.has_stretch, s.publisher_present, s.recording, s.root_frames, Boolean(s.options)))
    .u8(KIND[s.kind]).u8(STATE[s.state]).str(s.name).str(s.rig).u8(s.vertex_counts.length);
  for (const n of s.vertex_counts) w.u32(n);
  for (const v of s.grid_origin_m) w.f32(v);
  w.f32(s.grid_range_m).u8(s.position_bits).u8(s.compression_bits).u8(DELTA_FORMAT[s.delta_format]);
  if (s.options) w.u32(s.options);  // flag bit 4: the subscription options the stream offers
}

// Payload bytes and flags of one message description (PROTOCOL.md section 5).
function payload(m) {
  const w = new Bytes();
  let flags = 0;
  switch (m.type) {
    case 'HELLO': w.u16(m.protocol_version).u8(m.roles).u32(m.capabilities).str(m.token).str(m.client_name); break;
    case 'WELCOME': w.u16(m.protocol_version).u8(m.roles).u64(m.session_id).u32(m.capabilities).u64(m.server_time_us); break;
    case 'ERROR': flags = bits(m.closing); w.u16(m.code).u8(m.related_type).u32(m.stream_id).str(m.text); break;
    case 'PING': w.u64(m.send_us); break;
    case 'PONG': w.u64(m.ping_send_us).u64(m.receive_us).u64(m.send_us); break;
    case 'STATUS': w.utf8(m.text); break;
    case 'STREAM_LIST': w.u16(m.streams.length); for (const s of m.streams) streamRecord(w, s); break;
    case 'STREAM_ADVERTISE': streamRecord(w, m.stream); break;
    case 'STREAM_REMOVED': case 'UNSUBSCRIBE': case 'KEYFRAME_REQUEST': w.u32(m.stream_id); break;
    case 'SUBSCRIBE':
      flags = bits(m.want_stretch, m.want_normals, m.auto_lod, Boolean(m.options));
      w.u32(m.stream_id).str(m.stream_name).u8(m.lod);
      if (m.options) w.u32(m.options);  // flag bit 3: the variant (bit 0 no_wrinkles)
      break;
    case 'FRAME':
      flags = bits(m.keyframe, m.stretch, m.normals, m.root, m.ack);
      w.u32(m.stream_id).u64(m.sequence).u8(m.lod).u64(m.capture_us).u64(m.receipt_us)
        .u64(m.encode_done_us).u32(m.dropped_since_last).u64(m.send_us).hex(m.payload_hex);
      break;
    case 'FRAME_ACK':
      w.u32(m.stream_id).u64(m.sequence).u8(m.lod).u32(m.bytes).u32(m.decode_us).u64(m.send_us);
      if (m.frames) { flags = bits(true); w.u16(m.frames); }
      break;
    case 'PLAYBACK_CONTROL': w.u32(m.stream_id).u8(ACTION[m.action]).f64(m.value); break;
    case 'PLAYBACK_STATE': flags = bits(m.playing, m.loop); w.u32(m.stream_id).f64(m.speed).f64(m.position_s).f64(m.duration_s); break;
    case 'RECORD_CONTROL': w.u32(m.stream_id).u8(RECORD[m.action]).str(m.name); break;
    case 'PUBLISH_SAMPLE':
      w.u32(m.stream_id).str(m.stream_name).u8(FORMAT[m.format]).u64(m.capture_us);
      if (m.format === 'json' || m.format === 'leap') w.utf8(m.text);
      if (m.format === 'angles') {
        flags = bits(m.root !== null);
        w.u16(m.joints.length);
        for (const j of m.joints) { w.u16(j.index); for (const a of j.angles_rad) w.f32(a); }
        if (m.root) { for (const p of m.root.position_m) w.f32(p); for (const q of m.root.rotation) w.f32(q); }
      }
      if (m.format === 'joint_poses') {
        w.u16(m.joints.length);
        for (const j of m.joints) { w.u16(j.index); for (const p of j.position_m) w.f32(p); for (const q of j.orientation) w.f32(q); }
      }
      break;
    default: throw new Error(`no such type ${m.type}`);
  }
  return { flags, bytes: w.b };
}

function message(m, { version = 1, magic = 0xc8, type = TYPES[m.type], flags, length } = {}) {
  const p = payload(m);
  return new Bytes().u8(magic).u8(version).u8(type).u8(flags ?? p.flags).u32(length ?? p.bytes.length).raw(p.bytes).b;
}
const hex = (bytes) => Buffer.from(bytes).toString('hex');

const hexOf = (bytes) => Buffer.from(bytes).toString('hex');

// --- valid vectors -----------------------------------------------------------------------
const T0 = 1700000000000000n;  // 2023-11-14T22:13:20Z in µs
const t = (d) => String(T0 + BigInt(d));
const handRecord = {
  stream_id: 1, name: 'hand', rig: 'webxr-right', kind: 'replay', state: 'playing',
  has_stretch: true, publisher_present: false, recording: false, root_frames: false, vertex_counts: [1360, 4630, 18514],
  grid_origin_m: [-0.1875, 0.875, -0.25], grid_range_m: 0.375, position_bits: 14, compression_bits: 8,
  delta_format: 'from_keyframe',
};
const liveRecord = {
  stream_id: 7, name: 'left hand ✋', rig: 'webxr-left', kind: 'live', state: 'publisher_gone',
  has_stretch: false, publisher_present: false, recording: true, root_frames: false, vertex_counts: [1360],
  grid_origin_m: [0, 0, 0], grid_range_m: 1, position_bits: 8, compression_bits: 4,
  delta_format: 'positions',
};
const fingerRecord = {
  stream_id: 2, name: 'finger', rig: 'builtin:finger', kind: 'live', state: 'playing',
  has_stretch: true, publisher_present: true, recording: false, root_frames: false,
  vertex_counts: [1394, 5570, 22274, 89090, 356354],
  grid_origin_m: [-0.0625, -0.0625, -0.0078125], grid_range_m: 0.125, position_bits: 24, compression_bits: 16,
  delta_format: 'from_previous',
};
const sampleJson = '{"t":0.5,"angles":{"index-finger-phalanx-proximal":[45,0,0]},"root":{"position":[0,0,0],"rotation":[0,0,0,1]}}';
const leapJson = '{"id":12,"timestamp":123456789,"hands":[{"id":3,"type":"right","palmPosition":[0,200,0]}],"pointables":[]}';

const valid = [
  ['hello-viewer', { type: 'HELLO', protocol_version: 1, roles: 1, capabilities: 0x000f, token: '', client_name: 'handcast-view 0.1' }],
  ['hello-publisher-controller-token', { type: 'HELLO', protocol_version: 1, roles: 6, capabilities: 0, token: 's3cret-τ', client_name: '' }],
  ['hello-future-version-all-roles', { type: 'HELLO', protocol_version: 3, roles: 7, capabilities: 0xffffffff, token: 'x', client_name: 'viewer' }],
  ['welcome', { type: 'WELCOME', protocol_version: 1, roles: 5, session_id: '18364758544493064720', capabilities: 0x03ff, server_time_us: t(0) }],
  ['error-unknown-stream', { type: 'ERROR', closing: false, code: 4, related_type: 0x20, stream_id: 0, text: 'SUBSCRIBE.stream_name: no stream named "hnad"' }],
  ['error-closing-version', { type: 'ERROR', closing: true, code: 2, related_type: 0x01, stream_id: 0, text: 'protocol version 0 is not supported; this server speaks 1..1' }],
  ['error-future-code-with-stream', { type: 'ERROR', closing: false, code: 65535, related_type: 0, stream_id: 4294967295, text: '' }],
  ['ping', { type: 'PING', send_us: t(17) }],
  ['pong', { type: 'PONG', ping_send_us: t(17), receive_us: t(420), send_us: t(431) }],
  ['status', { type: 'STATUS', text: '{"streams":2,"viewers":3,"fps":{"hand":60.0}}' }],
  ['status-empty', { type: 'STATUS', text: '' }],
  ['stream-list-empty', { type: 'STREAM_LIST', streams: [] }],
  ['stream-list-two', { type: 'STREAM_LIST', streams: [handRecord, fingerRecord] }],
  ['stream-advertise-live-recording', { type: 'STREAM_ADVERTISE', stream: liveRecord }],
  ['stream-advertise-paused-waiting', { type: 'STREAM_ADVERTISE', stream: { ...handRecord, stream_id: 9, state: 'paused', has_stretch: false, rig: '', vertex_counts: [1, 2, 3, 4, 5, 6, 7, 8] } }],
  ['stream-advertise-waiting', { type: 'STREAM_ADVERTISE', stream: { ...liveRecord, stream_id: 10, name: 'x', state: 'waiting', recording: false } }],
  ['stream-advertise-ended', { type: 'STREAM_ADVERTISE', stream: { ...handRecord, stream_id: 11, state: 'ended' } }],
  // A grid as the server sends it: the rig's reach box rounded to micrometres, as binary32.
  ['stream-advertise-grid-micrometres', { type: 'STREAM_ADVERTISE', stream: {
    ...handRecord, stream_id: 12, name: 'webxr', has_stretch: false, vertex_counts: [4630],
    grid_origin_m: [Math.fround(-0.141235), Math.fround(1.208765), Math.fround(-0.441235)],
    grid_range_m: Math.fround(0.28247), position_bits: 14, compression_bits: 8, delta_format: 'from_keyframe' } }],
  // Issue 15: a live stream of root frames (record flag bit 3).
  ['stream-advertise-root-frames', { type: 'STREAM_ADVERTISE', stream: { ...liveRecord, stream_id: 13, name: 'live', publisher_present: true, recording: false, root_frames: true, state: 'playing', delta_format: 'from_keyframe' } }],
  // Flag bit 4: the subscription options the stream offers (bit 0 no_wrinkles; section 5).
  ['stream-advertise-options', { type: 'STREAM_ADVERTISE', stream: { ...handRecord, stream_id: 14, options: 1 } }],
  ['stream-advertise-options-unknown-bits', { type: 'STREAM_ADVERTISE', stream: { ...liveRecord, stream_id: 15, options: 0x80000003 } }],
  ['stream-removed', { type: 'STREAM_REMOVED', stream_id: 7 }],
  ['subscribe-by-name', { type: 'SUBSCRIBE', stream_id: 0, stream_name: 'hand', lod: 1, want_stretch: true, want_normals: false, auto_lod: false }],
  ['subscribe-by-id-normals', { type: 'SUBSCRIBE', stream_id: 2, stream_name: '', lod: 0, want_stretch: false, want_normals: true, auto_lod: false }],
  // auto_lod: lod is the highest level accepted, 255 no limit (section 7, adaptive level of detail).
  ['subscribe-auto-lod', { type: 'SUBSCRIBE', stream_id: 1, stream_name: '', lod: 255, want_stretch: true, want_normals: false, auto_lod: true }],
  ['subscribe-auto-lod-by-name', { type: 'SUBSCRIBE', stream_id: 0, stream_name: 'hand', lod: 2, want_stretch: false, want_normals: false, auto_lod: true }],
  // Flag bit 3: the variant, a u32 of options after lod (bit 0 no_wrinkles); the codecs keep any
  // bit, the server refuses one it does not know (invalid_argument).
  ['subscribe-no-wrinkles', { type: 'SUBSCRIBE', stream_id: 0, stream_name: 'hand', lod: 2, want_stretch: true, want_normals: false, auto_lod: true, options: 1 }],
  ['subscribe-options-unknown-bit', { type: 'SUBSCRIBE', stream_id: 3, stream_name: '', lod: 0, want_stretch: false, want_normals: false, auto_lod: false, options: 0x40000000 }],
  ['unsubscribe', { type: 'UNSUBSCRIBE', stream_id: 2 }],
  ['keyframe-request', { type: 'KEYFRAME_REQUEST', stream_id: 1 }],
  ['frame-delta-lod1', {
    type: 'FRAME', keyframe: false, stretch: false, normals: true, root: false, stream_id: 7, sequence: '1000', lod: 1,
    capture_us: t(0), receipt_us: t(1500), encode_done_us: t(2250), dropped_since_last: 3, send_us: t(2400),
    payload_hex: '01020304',
  }],
  ['frame-keyframe-stretch', {
    type: 'FRAME', keyframe: true, stretch: true, normals: false, root: false, stream_id: 1, sequence: '18446744073709551615', lod: 2,
    capture_us: t(-5), receipt_us: t(0), encode_done_us: t(900), dropped_since_last: 0, send_us: t(950),
    payload_hex: '445241434f02020101000000',  // "DRACO" and a few header bytes
  }],
  ['frame-empty-payload-all-flags', {
    type: 'FRAME', keyframe: true, stretch: true, normals: true, root: false, stream_id: 4294967295, sequence: '0', lod: 255,
    capture_us: '0', receipt_us: '0', encode_done_us: '0', dropped_since_last: 4294967295, send_us: '18446744073709551615',
    payload_hex: '',
  }],
  // A root frame (issue 15): the payload starts with the root, f32 position_m (0.15, 1.25, -0.35)
  // and rotation (x, y, z, w) = (0, 0.6, 0, 0.8), then the Draco bytes.
  ['frame-root-keyframe', {
    type: 'FRAME', keyframe: true, stretch: true, normals: true, root: true, stream_id: 13, sequence: '1', lod: 0,
    capture_us: t(0), receipt_us: t(700), encode_done_us: t(1900), dropped_since_last: 0, send_us: t(2000),
    payload_hex: hexOf(new Bytes().f32(0.15).f32(1.25).f32(-0.35).f32(0).f32(0.6).f32(0).f32(0.8).hex('445241434f02020101000000').b),
  }],
  // The ack of frame-delta-lod1: 61 bytes as received (57 + 4), decoded 850 µs after it arrived.
  ['frame-ack', { type: 'FRAME_ACK', stream_id: 7, sequence: '1000', lod: 1, bytes: 61, decode_us: 850, send_us: t(2400) }],
  ['frame-ack-extremes', { type: 'FRAME_ACK', stream_id: 4294967295, sequence: '18446744073709551615', lod: 7, bytes: 4294967295, decode_us: 0, send_us: '0' }],
  ['frame-ack-counted', { type: 'FRAME_ACK', stream_id: 7, sequence: '1004', lod: 1, bytes: 61, decode_us: 850, send_us: t(2466), frames: 4 }],
  // Sparse acknowledgements (issue 10): frame-delta-lod1 as a viewer granted sparse_acks gets it
  // when the server asks for its FRAME_ACK (flag bit 4, per viewer like send_us).
  ['frame-delta-ack', {
    type: 'FRAME', keyframe: false, stretch: false, normals: true, root: false, ack: true, stream_id: 7, sequence: '1000', lod: 1,
    capture_us: t(0), receipt_us: t(1500), encode_done_us: t(2250), dropped_since_last: 3, send_us: t(2400),
    payload_hex: '01020304',
  }],
  ['playback-control-play', { type: 'PLAYBACK_CONTROL', stream_id: 1, action: 'play', value: 0 }],
  ['playback-control-pause', { type: 'PLAYBACK_CONTROL', stream_id: 1, action: 'pause', value: 0 }],
  ['playback-control-seek', { type: 'PLAYBACK_CONTROL', stream_id: 1, action: 'seek', value: 1.25 }],
  ['playback-control-speed', { type: 'PLAYBACK_CONTROL', stream_id: 1, action: 'speed', value: 0.5 }],
  ['playback-control-loop-off', { type: 'PLAYBACK_CONTROL', stream_id: 1, action: 'loop', value: 0 }],
  ['playback-state', { type: 'PLAYBACK_STATE', playing: true, loop: true, stream_id: 1, speed: 1, position_s: 0.75, duration_s: 1.6640625 }],
  ['playback-state-paused', { type: 'PLAYBACK_STATE', playing: false, loop: false, stream_id: 3, speed: 2.5, position_s: 0, duration_s: 0 }],
  ['record-control-start', { type: 'RECORD_CONTROL', stream_id: 2, action: 'start', name: 'session-1' }],
  ['record-control-stop', { type: 'RECORD_CONTROL', stream_id: 2, action: 'stop', name: '' }],
  ['publish-json-by-name', { type: 'PUBLISH_SAMPLE', stream_id: 0, stream_name: 'finger', format: 'json', capture_us: t(0), text: sampleJson }],
  ['publish-angles-with-root', {
    type: 'PUBLISH_SAMPLE', stream_id: 2, stream_name: '', format: 'angles', capture_us: t(16667),
    joints: [{ index: 1, angles_rad: [0.5, -0.125, 0] }, { index: 2, angles_rad: [1.25, 0, 0.0625] }],
    root: { position_m: [0.01, -0.25, 1.5], rotation: [0, 0, 0.5, 0.75] },
  }],
  ['publish-angles-no-root', {
    type: 'PUBLISH_SAMPLE', stream_id: 2, stream_name: '', format: 'angles', capture_us: '0',
    joints: [{ index: 65535, angles_rad: [-3.140625, 3.140625, 0] }], root: null,
  }],
  ['publish-angles-root-only', {
    type: 'PUBLISH_SAMPLE', stream_id: 0, stream_name: 'hand', format: 'angles', capture_us: t(1),
    joints: [], root: { position_m: [0, 0, 0], rotation: [0, 0, 0, 1] },
  }],
  ['publish-joint-poses', {
    type: 'PUBLISH_SAMPLE', stream_id: 5, stream_name: '', format: 'joint_poses', capture_us: t(33333),
    joints: [
      { index: 0, position_m: [0.125, 1.25, -0.375], orientation: [0, 0, 0, 1] },
      { index: 24, position_m: [0.0625, 1.4375, -0.5], orientation: [0.5, -0.5, 0.5, 0.5] },
    ],
  }],
  ['publish-leap', { type: 'PUBLISH_SAMPLE', stream_id: 0, stream_name: 'hand', format: 'leap', capture_us: t(2), text: leapJson }],
];

// --- invalid vectors: one fault each (PROTOCOL.md section 10 gives the order of checks) -------
const M = Object.fromEntries(valid);
const withBytes = (bytes, at, values) => { const b = [...bytes]; values.forEach((v, i) => { b[at + i] = v; }); return b; };
const frameLimit = 4194304, controlLimit = 65536;
const header = (type, flags, length) => new Bytes().u8(0xc8).u8(1).u8(type).u8(flags).u32(length).b;
const longName = 'n'.repeat(129);
// The stream record's grid is its last 19 bytes (origin 12, range 4, three u8).
const GRID_BYTES = 19;
const atGrid = (m, offset, values) => { const b = message(m); return withBytes(b, b.length - GRID_BYTES + offset, values); };
const withoutGrid = (bytes) => { const b = bytes.slice(0, bytes.length - GRID_BYTES); const n = b.length - 8; b[4] = n & 0xff; b[5] = (n >> 8) & 0xff; b[6] = 0; b[7] = 0; return b; };

const invalid = [
  ['empty', [], 'malformed', 'no header at all'],
  ['header-truncated', [0xc8, 0x01, 0x04, 0x00, 0x08, 0x00, 0x00], 'malformed', 'seven bytes of header'],
  ['bad-magic-http', Buffer.from('GET /ws HTTP/1.1\r\n\r\n'), 'malformed', 'an HTTP request on the TCP port'],
  ['bad-magic', withBytes(message(M.ping), 0, [0x48]), 'malformed', 'magic 0x48'],
  ['version-0', message(M.ping, { version: 0 }), 'unsupported_version', 'header version byte 0'],
  ['version-2', message(M.ping, { version: 2 }), 'unsupported_version', 'header version byte 2'],
  ['frame-too-large', header(0x23, 0, frameLimit - 8 + 1), 'too_large', 'FRAME of 4 MiB + 1 byte; refused from the header alone'],
  ['control-too-large', header(0x04, 0, controlLimit - 8 + 1), 'too_large', 'PING of 64 KiB + 1 byte; refused from the header alone'],
  ['unknown-type-too-large', header(0x7f, 0, controlLimit - 8 + 1), 'too_large', 'an unknown type gets the control limit'],
  ['length-exceeds-bytes', message(M.ping, { length: 9 }), 'malformed', 'payload_length 9, 8 bytes follow'],
  ['trailing-byte', [...message(M.ping, { length: 9 }), 0x00], 'malformed', 'PING with 9 payload bytes'],
  ['length-short', message(M.ping, { length: 7 }), 'malformed', 'payload_length 7, 8 bytes follow'],
  ['unknown-type', [...header(0x7f, 0, 0)], 'malformed', 'type 0x7f'],
  ['type-zero', [...header(0x00, 0, 0)], 'malformed', 'type 0x00'],
  ['ping-flags', message(M.ping, { flags: 1 }), 'malformed', 'PING defines no flags'],
  ['frame-flag-bit3', message(M['frame-delta-lod1'], { flags: 0x08 }), 'malformed', 'FRAME flag root (bit 3) with a 4-byte payload: the root alone is 28 (bit 3 was undefined before issue 15)'],
  ['frame-flag-bit5', message(M['frame-delta-lod1'], { flags: 0x24 }), 'malformed', 'FRAME bit 5 undefined (bit 4 is ack since issue 10)'],
  ['frame-root-nan', (() => { const b = message(M['frame-root-keyframe']); return withBytes(b, 57 + 4, [0x00, 0x00, 0xc0, 0x7f]); })(), 'malformed', 'root.position_m[1] NaN'],
  ['frame-root-short', message({ ...M['frame-root-keyframe'], payload_hex: '0000000000000000000000000000000000000000000000000000' }), 'malformed', 'flag root, 26 payload bytes'],
  ['subscribe-flag-bit3', message(M['subscribe-by-name'], { flags: 0x09 }), 'malformed', 'SUBSCRIBE bit 3 (options, since issue 11) without its u32 options field'],
  ['subscribe-flag-bit4', message(M['subscribe-by-name'], { flags: 0x11 }), 'malformed', 'SUBSCRIBE bit 4 undefined (bit 3 is options)'],
  ['subscribe-options-zero', (() => { const m = message(M['subscribe-no-wrinkles']); return withBytes(m, m.length - 4, [0, 0, 0, 0]); })(), 'malformed', 'flag options with options 0 (a second encoding of no options)'],
  ['subscribe-options-cut', (() => { const m = message(M['subscribe-no-wrinkles']); return withBytes(m.slice(0, -1), 4, [m.length - 9]); })(), 'malformed', 'options cut to 3 bytes'],
  ['hello-roles-zero', withBytes(message(M['hello-viewer']), 10, [0]), 'malformed', 'HELLO.roles 0'],
  ['hello-roles-unknown-bit', withBytes(message(M['hello-viewer']), 10, [0x09]), 'malformed', 'HELLO.roles bit 3'],
  ['hello-token-past-end', withBytes(message(M['hello-viewer']), 15, [0xff, 0x00]), 'malformed', 'token length 255 runs past the payload'],
  ['hello-name-too-long', message({ ...M['hello-viewer'], client_name: longName }), 'malformed', 'client_name of 129 bytes'],
  ['hello-token-too-long', message({ ...M['hello-viewer'], token: 't'.repeat(1025) }), 'malformed', 'token of 1025 bytes'],
  ['hello-name-bad-utf8', message({ ...M['hello-viewer'], client_name: 'ab' }, {}).map((x, i, a) => (i === a.length - 1 ? 0xc3 : x)), 'malformed', 'client_name ends in half a two-byte sequence'],
  ['hello-name-overlong-utf8', (() => { const m = message({ ...M['hello-viewer'], client_name: 'ab' }); m[m.length - 2] = 0xc0; m[m.length - 1] = 0xaf; return m; })(), 'malformed', 'overlong encoding of "/"'],
  ['hello-name-surrogate', (() => { const b = new Bytes().u16(1).u8(1).u32(0).str('').u16(3).raw([0xed, 0xa0, 0x80]).b; return [...header(0x01, 0, b.length), ...b]; })(), 'malformed', 'UTF-8 of the surrogate U+D800'],
  ['hello-name-above-10ffff', (() => { const b = new Bytes().u16(1).u8(1).u32(0).str('').u16(4).raw([0xf4, 0x90, 0x80, 0x80]).b; return [...header(0x01, 0, b.length), ...b]; })(), 'malformed', 'UTF-8 of U+110000'],
  ['welcome-truncated', (() => { const m = message(M.welcome); return [...header(0x02, 0, 22), ...m.slice(8, 30)]; })(), 'malformed', 'WELCOME one byte short'],
  ['error-text-too-long', message({ ...M['error-unknown-stream'], text: 'e'.repeat(4097) }), 'malformed', 'ERROR.text of 4097 bytes'],
  ['error-flag-bit1', message(M['error-unknown-stream'], { flags: 0x02 }), 'malformed', 'ERROR bit 1 undefined'],
  ['status-bad-utf8', [...header(0x06, 0, 2), 0x7b, 0xff], 'malformed', 'STATUS text with byte 0xff'],
  ['stream-list-count-past-end', [...header(0x10, 0, 2), 0x01, 0x00], 'malformed', 'one record announced, none present'],
  ['stream-list-huge-count', [...header(0x10, 0, 2), 0xff, 0xff], 'malformed', '65535 records announced in 2 bytes: refused before anything is reserved'],
  ['stream-record-id-zero', message({ type: 'STREAM_ADVERTISE', stream: { ...handRecord, stream_id: 0 } }), 'malformed', 'stream_id 0'],
  ['stream-record-flag-bit4', withBytes(message(M['stream-advertise-live-recording']), 12, [0x14]), 'malformed', 'record flags bit 4 (options, since issue 11) without its u32 options field'],
  ['stream-record-flag-bit5', withBytes(message(M['stream-advertise-live-recording']), 12, [0x24]), 'malformed', 'record flags bit 5 (bit 4 is options since issue 11)'],
  ['stream-record-options-zero', (() => { const m = message(M['stream-advertise-options']); return withBytes(m, m.length - 4, [0, 0, 0, 0]); })(), 'malformed', 'record flag options with options 0'],
  ['stream-record-kind-3', withBytes(message(M['stream-advertise-live-recording']), 13, [3]), 'malformed', 'kind 3'],
  ['stream-record-state-0', withBytes(message(M['stream-advertise-live-recording']), 14, [0]), 'malformed', 'state 0'],
  ['stream-record-state-6', withBytes(message(M['stream-advertise-live-recording']), 14, [6]), 'malformed', 'state 6'],
  ['stream-record-empty-name', message({ type: 'STREAM_ADVERTISE', stream: { ...handRecord, name: '' } }), 'malformed', 'empty stream name'],
  ['stream-record-no-lods', message({ type: 'STREAM_ADVERTISE', stream: { ...handRecord, vertex_counts: [] } }), 'malformed', 'lod_count 0'],
  ['stream-record-nine-lods', message({ type: 'STREAM_ADVERTISE', stream: { ...handRecord, vertex_counts: [1, 2, 3, 4, 5, 6, 7, 8, 9] } }), 'malformed', 'lod_count 9'],
  ['stream-record-grid-missing', withoutGrid(message(M['stream-advertise-live-recording'])), 'malformed', 'a record without the grid (the layout before it was added)'],
  ['stream-record-grid-origin-nan', atGrid(M['stream-advertise-live-recording'], 4, [0x00, 0x00, 0xc0, 0x7f]), 'malformed', 'grid_origin_m[1] NaN'],
  ['stream-record-grid-origin-infinite', atGrid(M['stream-advertise-live-recording'], 0, [0x00, 0x00, 0x80, 0xff]), 'malformed', 'grid_origin_m[0] -infinity'],
  ['stream-record-grid-range-zero', atGrid(M['stream-advertise-live-recording'], 12, [0x00, 0x00, 0x00, 0x00]), 'malformed', 'grid_range_m 0'],
  ['stream-record-grid-range-negative', atGrid(M['stream-advertise-live-recording'], 12, [0x00, 0x00, 0x80, 0xbf]), 'malformed', 'grid_range_m -1'],
  ['stream-record-grid-range-infinite', atGrid(M['stream-advertise-live-recording'], 12, [0x00, 0x00, 0x80, 0x7f]), 'malformed', 'grid_range_m +infinity'],
  ['stream-record-position-bits-7', atGrid(M['stream-advertise-live-recording'], 16, [7]), 'malformed', 'position_bits 7'],
  ['stream-record-position-bits-25', atGrid(M['stream-advertise-live-recording'], 16, [25]), 'malformed', 'position_bits 25'],
  ['stream-record-compression-bits-3', atGrid(M['stream-advertise-live-recording'], 17, [3]), 'malformed', 'compression_bits 3'],
  ['stream-record-compression-bits-17', atGrid(M['stream-advertise-live-recording'], 17, [17]), 'malformed', 'compression_bits 17'],
  ['stream-record-delta-format-0', atGrid(M['stream-advertise-live-recording'], 18, [0]), 'malformed', 'delta_format 0'],
  ['stream-record-delta-format-4', atGrid(M['stream-advertise-live-recording'], 18, [4]), 'malformed', 'delta_format 4'],
  ['stream-list-second-record-grid-nan', withBytes(message(M['stream-list-two']), message(M['stream-list-two']).length - 19 + 8, [0x00, 0x00, 0xc0, 0x7f]), 'malformed', 'the second record\'s grid_origin_m[2] NaN'],
  ['stream-removed-id-zero', message({ type: 'STREAM_REMOVED', stream_id: 0 }), 'malformed', 'stream_id 0'],
  ['subscribe-both-id-and-name', message({ ...M['subscribe-by-name'], stream_id: 1 }), 'malformed', 'stream ref with an id and a name'],
  ['subscribe-neither-id-nor-name', message({ ...M['subscribe-by-name'], stream_name: '' }), 'malformed', 'stream ref with neither'],
  ['subscribe-name-too-long', message({ ...M['subscribe-by-name'], stream_name: longName }), 'malformed', 'stream name of 129 bytes'],
  ['unsubscribe-id-zero', message({ type: 'UNSUBSCRIBE', stream_id: 0 }), 'malformed', 'stream_id 0'],
  ['keyframe-request-short', [...header(0x22, 0, 3), 1, 0, 0], 'malformed', 'three bytes of stream_id'],
  ['frame-id-zero', message({ ...M['frame-delta-lod1'], stream_id: 0 }), 'malformed', 'stream_id 0'],
  ['frame-ack-flag-bit0', message(M['frame-ack'], { flags: 0x01 }), 'malformed', 'FRAME_ACK flag counted without its frames field'],
  ['frame-ack-stream-id-zero', message({ ...M['frame-ack'], stream_id: 0 }), 'malformed', 'stream_id 0'],
  ['frame-ack-sequence-zero', message({ ...M['frame-ack'], sequence: '0' }), 'malformed', 'sequence 0'],
  ['frame-ack-lod-8', message({ ...M['frame-ack'], lod: 8 }), 'malformed', 'lod 8; a stream has at most 8 levels (0..7)'],
  ['frame-ack-trailing-byte', (() => { const m = message(M['frame-ack']); return [...withBytes(m, 4, [30]), 0]; })(), 'malformed', 'FRAME_ACK with 30 payload bytes'],
  ['frame-ack-truncated', (() => { const m = message(M['frame-ack']); return withBytes(m.slice(0, -1), 4, [28]); })(), 'malformed', 'FRAME_ACK one byte short'],
  ['frame-ack-counted-zero', (() => { const m = message(M['frame-ack-counted']); return withBytes(m, m.length - 2, [0, 0]); })(), 'malformed', 'FRAME_ACK counted, frames 0'],
  ['frame-ack-flag-bit1', message(M['frame-ack'], { flags: 0x02 }), 'malformed', 'FRAME_ACK defines flag bit 0 only'],
  ['frame-header-truncated', [...header(0x23, 0, 48), ...message(M['frame-delta-lod1']).slice(8, 56)], 'malformed', 'frame header one byte short'],
  ['playback-control-action-0', withBytes(message(M['playback-control-seek']), 12, [0]), 'malformed', 'action 0'],
  ['playback-control-action-6', withBytes(message(M['playback-control-seek']), 12, [6]), 'malformed', 'action 6'],
  ['playback-control-nan', message({ ...M['playback-control-seek'], value: NaN }), 'malformed', 'value NaN'],
  ['playback-control-infinity', message({ ...M['playback-control-speed'], value: Infinity }), 'malformed', 'value +inf'],
  ['playback-state-nan-position', message({ ...M['playback-state'], position_s: NaN }), 'malformed', 'position_s NaN'],
  ['playback-state-flag-bit2', message(M['playback-state'], { flags: 0x07 }), 'malformed', 'PLAYBACK_STATE bit 2 undefined'],
  ['record-control-action-3', withBytes(message(M['record-control-start']), 12, [3]), 'malformed', 'action 3'],
  ['publish-format-0', withBytes(message(M['publish-angles-no-root']), 14, [0]), 'malformed', 'format 0'],
  ['publish-format-5', withBytes(message(M['publish-angles-no-root']), 14, [5]), 'malformed', 'format 5'],
  ['publish-root-flag-on-json', message(M['publish-json-by-name'], { flags: 1 }), 'malformed', 'has_root with format json'],
  ['publish-no-stream', message({ ...M['publish-json-by-name'], stream_name: '' }), 'malformed', 'stream ref with neither'],
  ['publish-capture-truncated', [...header(0x40, 0, 10), 2, 0, 0, 0, 0, 0, 2, 0, 0, 0], 'malformed', 'capture_us cut short'],
  ['publish-json-empty', message({ ...M['publish-json-by-name'], text: '' }), 'bad_sample', 'empty JSON sample'],
  ['publish-leap-bad-utf8', [...message({ ...M['publish-leap'], text: '{}' }).slice(0, -1), 0xfe], 'bad_sample', 'Leap text with byte 0xfe'],
  ['publish-angles-no-count', message({ ...M['publish-angles-no-root'] }).slice(0, 23).map((x, i) => (i === 4 ? 15 : x)), 'bad_sample', 'angles body without joint_count'],
  ['publish-angles-count-past-end', withBytes(message(M['publish-angles-no-root']), 23, [2, 0]), 'bad_sample', 'two joints announced, one present'],
  ['publish-angles-huge-count', (() => { const m = message({ ...M['publish-angles-no-root'], joints: [] }); return withBytes(m, 23, [0xff, 0xff]); })(), 'bad_sample', '65535 joints announced, none present'],
  ['publish-angles-257-joints', message({ ...M['publish-angles-no-root'], joints: Array.from({ length: 257 }, (_, i) => ({ index: i, angles_rad: [0, 0, 0] })) }), 'bad_sample', '257 joints'],
  ['publish-angles-trailing', (() => { const m = message(M['publish-angles-no-root']); return [...withBytes(m, 4, [m.length - 8 + 1]), 0]; })(), 'bad_sample', 'a byte after the last joint'],
  ['publish-angles-root-flag-no-root', message(M['publish-angles-no-root'], { flags: 1 }), 'bad_sample', 'has_root set, root bytes missing'],
  ['publish-angles-nan', message({ ...M['publish-angles-no-root'], joints: [{ index: 3, angles_rad: [0, NaN, 0] }] }), 'bad_sample', 'abd_rad NaN'],
  ['publish-angles-root-inf', message({ ...M['publish-angles-with-root'], root: { position_m: [0, -Infinity, 0], rotation: [0, 0, 0, 1] } }), 'bad_sample', 'root position -inf'],
  ['publish-joint-poses-nan', message({ ...M['publish-joint-poses'], joints: [{ index: 0, position_m: [0, 0, 0], orientation: [0, 0, 0, NaN] }] }), 'bad_sample', 'orientation w NaN'],
  ['publish-joint-poses-partial-joint', (() => { const m = message(M['publish-joint-poses']); const cut = m.slice(0, m.length - 1); return withBytes(cut, 4, [cut.length - 8]); })(), 'bad_sample', 'the last joint one byte short'],
];

const CODES = {
  malformed: 1, unsupported_version: 2, not_authenticated: 3, unknown_stream: 4, bad_sample: 5,
  rate_limited: 6, too_large: 7, publisher_exists: 8, forbidden: 9, slow_consumer: 10,
  internal: 11, unexpected_message: 12, invalid_argument: 13, timeout: 14, shutting_down: 15,
  too_many_connections: 16,
};

// JSON with one vector per line: diffs of the golden files stay readable.
function render(intro, vectors) {
  const lines = vectors.map((v) => '    ' + JSON.stringify(v));
  return `{\n  "about": ${JSON.stringify(intro)},\n  "vectors": [\n${lines.join(',\n')}\n  ]\n}\n`;
}
const about = 'Golden bytes of the handcast protocol v1 (protocol/PROTOCOL.md section 12). Written by protocol/vectors/generate.mjs; the hex is the truth both codecs are tested against.';
const outputs = {
  'messages.json': render(about, valid.map(([name, m]) => ({ name, message: m, hex: hex(message(m)) }))),
  'invalid.json': render(about, invalid.map(([name, bytes, error, why]) => {
    if (!(error in CODES)) throw new Error(error);
    return { name, hex: hex(bytes), error, code: CODES[error], why };
  })),
};

const check = process.argv.includes('--check');
let differs = false;
for (const [file, text] of Object.entries(outputs)) {
  const path = join(here, file);
  if (check) {
    let old = '';
    try { old = readFileSync(path, 'utf8'); } catch { /* missing */ }
    if (old !== text) { console.error(`${file}: differs from the generator's output`); differs = true; }
  } else {
    writeFileSync(path, text);
    console.log(`wrote ${path}`);
  }
}
process.exit(differs ? 1 : 0);
