// The handcast wire protocol v1 in JavaScript: an ES module with no dependencies, for the
// browser viewer and for node 20. protocol/PROTOCOL.md is normative; this file and the C++
// codec are both tested against the bytes in protocol/vectors/.
//
// Messages are plain objects whose keys are the field names of PROTOCOL.md section 5, with
// `type` the message's name ('FRAME'), booleans of the flags byte as booleans, enumerations as
// strings ('replay', 'seek', 'angles'), bit masks and error codes as numbers, and
//   - every u64 field (session_id, sequence, *_us) as a BigInt: microseconds since the epoch
//     would fit a Number until the year 2255, but session ids and sequences need all 64 bits,
//     and one rule for all u64 fields is harder to get wrong. The encoder also takes a Number
//     that is a safe integer. Use Number(x) for arithmetic on small differences.
//   - FRAME's payload as `payload`, a Uint8Array *view* of the bytes given to decodeMessage (no
//     copy: keep the input alive, or slice() it, while you need the payload).
//
// decodeMessage is safe for untrusted input: any bytes give a message or a ProtocolError
// (`.code` the error code to report, section 9), never a read out of bounds; it may produce
// garbage data (well-formed nonsense, which the receiver checks). Every length and count is
// checked against the bytes that remain before anything is read or allocated.
//
//   const ws = new WebSocket(url, WEBSOCKET_SUBPROTOCOL); ws.binaryType = 'arraybuffer';
//   ws.onopen = () => ws.send(encodeMessage({ type: 'HELLO', protocol_version: 1,
//       roles: Role.viewer, capabilities: Capability.delta_frames, token: '', client_name: 'viewer' }));
//   ws.onmessage = (e) => { const m = decodeMessage(e.data); if (m.type === 'FRAME') ... };

export const MAGIC = 0xc8;
export const HEADER_VERSION = 1;
export const MIN_PROTOCOL_VERSION = 1;
export const MAX_PROTOCOL_VERSION = 1;
export const WEBSOCKET_SUBPROTOCOL = 'handcast.v1';
export const WEBSOCKET_PATH = '/ws';

export const HEADER_BYTES = 8;
export const FRAME_HEADER_BYTES = 57;
export const MAX_FRAME_MESSAGE_BYTES = 4 * 1024 * 1024;
export const MAX_CONTROL_MESSAGE_BYTES = 64 * 1024;
export const MAX_FRAME_PAYLOAD_BYTES = MAX_FRAME_MESSAGE_BYTES - FRAME_HEADER_BYTES;
export const MAX_NAME_BYTES = 128;
export const MAX_TOKEN_BYTES = 1024;
export const MAX_ERROR_TEXT_BYTES = 4096;
export const MAX_LODS = 8;
export const MAX_SAMPLE_JOINTS = 256;
// The stream record's grid (section 5).
export const MIN_POSITION_BITS = 8;
export const MAX_POSITION_BITS = 24;
export const MIN_COMPRESSION_BITS = 4;
export const MAX_COMPRESSION_BITS = 16;

export const MessageType = Object.freeze({
  HELLO: 0x01, WELCOME: 0x02, ERROR: 0x03, PING: 0x04, PONG: 0x05, STATUS: 0x06,
  STREAM_LIST: 0x10, STREAM_ADVERTISE: 0x11, STREAM_REMOVED: 0x12,
  SUBSCRIBE: 0x20, UNSUBSCRIBE: 0x21, KEYFRAME_REQUEST: 0x22, FRAME: 0x23, FRAME_ACK: 0x24,
  PLAYBACK_CONTROL: 0x30, PLAYBACK_STATE: 0x31, RECORD_CONTROL: 0x32,
  PUBLISH_SAMPLE: 0x40,
});

export const ErrorCode = Object.freeze({
  malformed: 1, unsupported_version: 2, not_authenticated: 3, unknown_stream: 4,
  bad_sample: 5, rate_limited: 6, too_large: 7, publisher_exists: 8, forbidden: 9,
  slow_consumer: 10, internal: 11, unexpected_message: 12, invalid_argument: 13,
  timeout: 14, shutting_down: 15, too_many_connections: 16,
});

export const Role = Object.freeze({ viewer: 0x01, publisher: 0x02, controller: 0x04 });

export const Capability = Object.freeze({
  delta_frames: 1 << 0, stretch: 1 << 1, normals: 1 << 2, status: 1 << 3,
  samples_json: 1 << 4, samples_angles: 1 << 5, samples_joint_poses: 1 << 6,
  samples_leap: 1 << 7, playback_control: 1 << 8, recording: 1 << 9,
  frame_ack: 1 << 10, auto_lod: 1 << 11, root_frames: 1 << 12, sparse_acks: 1 << 13,
  meshopt_updates: 1 << 14,
});

/**
 * Subscription options (section 5, SUBSCRIBE): named booleans, one bit each, each turning
 * something of the default off. A stream record's `options` are those its stream offers; a
 * SUBSCRIBE's, the variant watched (0: the default).
 */
export const SubscribeOption = Object.freeze({ no_wrinkles: 1 << 0 });

/** FRAME flag root: the payload's first 28 bytes are the root transform (section 5, FRAME). */
export const FRAME_ROOT_BYTES = 28;

const TYPE_NAMES = Object.fromEntries(Object.entries(MessageType).map(([k, v]) => [v, k]));
const ERROR_NAMES = Object.fromEntries(Object.entries(ErrorCode).map(([k, v]) => [v, k]));
const KINDS = ['live', 'replay'];  // value - 1
const STATES = ['playing', 'paused', 'publisher_gone', 'ended', 'waiting'];
const ACTIONS = ['play', 'pause', 'seek', 'speed', 'loop'];
const RECORD_ACTIONS = ['start', 'stop'];
const FORMATS = ['json', 'angles', 'joint_poses', 'leap'];
const DELTA_FORMATS = ['positions', 'from_previous', 'from_keyframe'];

// Flag bits each type defines (section 4).
const DEFINED_FLAGS = {
  [MessageType.ERROR]: 0x01, [MessageType.SUBSCRIBE]: 0x0f, [MessageType.FRAME]: 0x1f,
  [MessageType.PLAYBACK_STATE]: 0x03, [MessageType.PUBLISH_SAMPLE]: 0x01, [MessageType.FRAME_ACK]: 0x01,
};
const GRID_BYTES = 4 * 4 + 1 + 1 + 1;  // the stream record's grid
const MIN_STREAM_RECORD_BYTES = 4 + 1 + 1 + 1 + (2 + 1) + 2 + 1 + 4 + GRID_BYTES;
const JOINT_ANGLES_BYTES = 2 + 3 * 4;
const JOINT_POSE_BYTES = 2 + 7 * 4;
const ROOT_BYTES = 7 * 4;

/** The name of an error code ('malformed'), or 'unknown' for a code this version lacks. */
export function errorCodeName(code) {
  return ERROR_NAMES[code] ?? 'unknown';
}

/** A refusal: `code` is the ErrorCode to send back, `codeName` its name. */
export class ProtocolError extends Error {
  constructor(code, message) {
    super(message);
    this.name = 'ProtocolError';
    this.code = code;
    this.codeName = errorCodeName(code);
  }
}

const utf8Decoder = new TextDecoder('utf-8', { fatal: true, ignoreBOM: true });
const utf8Encoder = new TextEncoder();
const hex2 = (v) => '0x' + v.toString(16).padStart(2, '0');
const typeLabel = (type) => TYPE_NAMES[type] ?? `type ${hex2(type)}`;

function asBytes(input) {
  if (input instanceof ArrayBuffer) return new Uint8Array(input);
  if (ArrayBuffer.isView(input)) return new Uint8Array(input.buffer, input.byteOffset, input.byteLength);
  throw new TypeError('expected an ArrayBuffer or a typed array');
}

/** Size limit of a whole message of this type byte (section 10). */
export function messageSizeLimit(type) {
  return type === MessageType.FRAME ? MAX_FRAME_MESSAGE_BYTES : MAX_CONTROL_MESSAGE_BYTES;
}

/**
 * Reads the 8-byte header at the start of `bytes` and checks magic, version and size against
 * min(messageSizeLimit(type), maxMessageBytes). The payload need not be there yet.
 * Returns {type, flags, payload_length, message_bytes}.
 */
export function decodeHeader(bytes, maxMessageBytes = MAX_FRAME_MESSAGE_BYTES) {
  const b = asBytes(bytes);
  if (b.length < HEADER_BYTES)
    throw new ProtocolError(ErrorCode.malformed, `header: ${b.length} bytes, a message starts with 8`);
  if (b[0] !== MAGIC)
    throw new ProtocolError(ErrorCode.malformed, `header.magic: ${hex2(b[0])}, expected 0xc8 (not a handcast message)`);
  if (b[1] !== HEADER_VERSION)
    throw new ProtocolError(ErrorCode.unsupported_version,
      `header.version: ${b[1]}, this peer reads version 1 (protocol versions ${MIN_PROTOCOL_VERSION}..${MAX_PROTOCOL_VERSION}, WebSocket subprotocol ${WEBSOCKET_SUBPROTOCOL})`);
  const type = b[2];
  const flags = b[3];
  const payload_length = new DataView(b.buffer, b.byteOffset, HEADER_BYTES).getUint32(4, true);
  const message_bytes = HEADER_BYTES + payload_length;
  const limit = Math.min(messageSizeLimit(type), maxMessageBytes);
  if (message_bytes > limit)
    throw new ProtocolError(ErrorCode.too_large, `${typeLabel(type)}: ${message_bytes} bytes, the limit is ${limit}`);
  return { type, flags, payload_length, message_bytes };
}

// --- decoding -------------------------------------------------------------------------------
// A cursor over one payload; a failure throws, so the first one is the error (section 10 gives
// the order). `fault` is the code of a failure: malformed, or bad_sample inside a sample body.
class Reader {
  constructor(bytes, typeName) {
    this.b = bytes;
    this.view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
    this.pos = 0;
    this.typeName = typeName;
    this.fault = ErrorCode.malformed;
    this.record = '';
  }
  remaining() { return this.b.length - this.pos; }
  fail(field, what, code = this.fault) {
    throw new ProtocolError(code, `${this.typeName}.${this.record}${field}: ${what}`);
  }
  need(n, field) {
    if (this.remaining() < n) this.fail(field, `truncated: needs ${n} bytes, ${this.remaining()} left`);
  }
  u8(f) { this.need(1, f); return this.b[this.pos++]; }
  u16(f) { this.need(2, f); const v = this.view.getUint16(this.pos, true); this.pos += 2; return v; }
  u32(f) { this.need(4, f); const v = this.view.getUint32(this.pos, true); this.pos += 4; return v; }
  u64(f) { this.need(8, f); const v = this.view.getBigUint64(this.pos, true); this.pos += 8; return v; }
  f32(f) { this.need(4, f); const v = this.view.getFloat32(this.pos, true); this.pos += 4; return v; }
  finiteF64(f) {
    this.need(8, f);
    const v = this.view.getFloat64(this.pos, true);
    this.pos += 8;
    if (!Number.isFinite(v)) this.fail(f, 'not a finite number');
    return v;
  }
  streamId(f) {
    const id = this.u32(f);
    if (id === 0) this.fail(f, '0; stream ids start at 1');
    return id;
  }
  utf8(bytes, field) {
    try { return utf8Decoder.decode(bytes); } catch { return this.fail(field, 'not valid UTF-8'); }
  }
  str(field, maxBytes, nonEmpty = false) {
    const n = this.u16(field);
    if (n > maxBytes) this.fail(field, `${n} bytes, the limit is ${maxBytes}`);
    this.need(n, field);
    const bytes = this.b.subarray(this.pos, this.pos + n);
    this.pos += n;
    if (nonEmpty && n === 0) this.fail(field, 'empty');
    return this.utf8(bytes, field);
  }
  text(field, nonEmpty) {
    const bytes = this.b.subarray(this.pos);
    this.pos = this.b.length;
    if (nonEmpty && bytes.length === 0) this.fail(field, 'empty');
    return this.utf8(bytes, field);
  }
  rest() { const bytes = this.b.subarray(this.pos); this.pos = this.b.length; return bytes; }
  end() {
    if (this.pos !== this.b.length)
      this.fail('payload', `${this.b.length - this.pos} bytes after the last field`, ErrorCode.malformed);
  }
  enumValue(field, names) {
    const v = this.u8(field);
    if (v < 1 || v > names.length) this.fail(field, `${v} is not a defined value`);
    return names[v - 1];
  }
  roles(field) {
    const roles = this.u8(field);
    if (roles === 0) this.fail(field, '0; at least one of viewer 0x01, publisher 0x02, controller 0x04');
    if (roles & ~0x07) this.fail(field, `${hex2(roles)} has bits other than 0x07`);
    return roles;
  }
  streamRef(m) {
    m.stream_id = this.u32('stream_id');
    m.stream_name = this.str('stream_name', MAX_NAME_BYTES);
    if ((m.stream_id !== 0) === (m.stream_name.length !== 0))
      this.fail('stream_id', m.stream_id !== 0
        ? 'and stream_name both set; exactly one names the stream'
        : '0 and stream_name empty; exactly one names the stream');
  }
  floats(n, where) {
    const out = new Array(n);
    for (let k = 0; k < n; k++) out[k] = this.f32(where);
    for (let k = 0; k < n; k++) if (!Number.isFinite(out[k])) this.fail(`${where}[${k}]`, 'not a finite number');
    return out;
  }
  jointCount(jointBytes, extraBytes) {
    const count = this.u16('joint_count');
    if (count > MAX_SAMPLE_JOINTS) this.fail('joint_count', `${count}, the limit is ${MAX_SAMPLE_JOINTS}`);
    const need = count * jointBytes + extraBytes;
    if (this.remaining() !== need)
      this.fail('joints', `${count} joints${extraBytes ? ' and the root' : ''} take ${need} bytes, ${this.remaining()} present`);
    return count;
  }
}

function readStreamRecord(r) {
  const s = {};
  s.stream_id = r.streamId('stream_id');
  const flags = r.u8('flags');
  if (flags & ~0x1f) r.fail('flags', `${hex2(flags)} has bits other than 0x1f`);
  s.has_stretch = (flags & 0x01) !== 0;
  s.publisher_present = (flags & 0x02) !== 0;
  s.recording = (flags & 0x04) !== 0;
  s.root_frames = (flags & 0x08) !== 0;
  s.kind = r.enumValue('kind', KINDS);
  s.state = r.enumValue('state', STATES);
  s.name = r.str('name', MAX_NAME_BYTES, true);
  s.rig = r.str('rig', MAX_NAME_BYTES);
  const lods = r.u8('lod_count');
  if (lods === 0 || lods > MAX_LODS) r.fail('lod_count', `${lods}, expected 1..${MAX_LODS}`);
  r.need(4 * lods, 'vertex_counts');
  s.vertex_counts = [];
  for (let i = 0; i < lods; i++) s.vertex_counts.push(r.u32('vertex_counts'));
  s.grid_origin_m = [];
  for (let a = 0; a < 3; a++) {
    const v = r.f32('grid_origin_m');
    if (!Number.isFinite(v)) r.fail(`grid_origin_m[${a}]`, 'not a finite number');
    s.grid_origin_m.push(v);
  }
  s.grid_range_m = r.f32('grid_range_m');
  if (!(Number.isFinite(s.grid_range_m) && s.grid_range_m > 0)) r.fail('grid_range_m', 'expected a finite number > 0');
  s.position_bits = r.u8('position_bits');
  if (s.position_bits < MIN_POSITION_BITS || s.position_bits > MAX_POSITION_BITS)
    r.fail('position_bits', `${s.position_bits}, expected ${MIN_POSITION_BITS}..${MAX_POSITION_BITS}`);
  s.compression_bits = r.u8('compression_bits');
  if (s.compression_bits < MIN_COMPRESSION_BITS || s.compression_bits > MAX_COMPRESSION_BITS)
    r.fail('compression_bits', `${s.compression_bits}, expected ${MIN_COMPRESSION_BITS}..${MAX_COMPRESSION_BITS}`);
  s.delta_format = r.enumValue('delta_format', DELTA_FORMATS);
  s.options = flags & 0x10 ? readOptions(r) : 0;
  return s;
}

// The u32 `options` a flag announces (SUBSCRIBE flag bit 3, the stream record's flag bit 4):
// never 0, so that a message has one encoding (no options: the flag clear, no field).
function readOptions(r) {
  const options = r.u32('options');
  if (options === 0) r.fail('options', '0 with its flag set (no options: flag clear)');
  return options;
}

function readFrameFields(r, flags, m) {
  m.keyframe = (flags & 0x01) !== 0;
  m.stretch = (flags & 0x02) !== 0;
  m.normals = (flags & 0x04) !== 0;
  m.root = (flags & 0x08) !== 0;
  m.ack = (flags & 0x10) !== 0;  // per viewer: the server asks for this FRAME's FRAME_ACK
  m.stream_id = r.streamId('stream_id');
  m.sequence = r.u64('sequence');
  m.lod = r.u8('lod');
  m.capture_us = r.u64('capture_us');
  m.receipt_us = r.u64('receipt_us');
  m.encode_done_us = r.u64('encode_done_us');
  m.dropped_since_last = r.u32('dropped_since_last');
  m.send_us = r.u64('send_us');
  return m;
}

function checkFrameRoot(r, payload) {
  if (payload.length < FRAME_ROOT_BYTES)
    r.fail('root', `flag root with a payload of ${payload.length} bytes; the root transform alone is ${FRAME_ROOT_BYTES}`);
  const view = new DataView(payload.buffer, payload.byteOffset, FRAME_ROOT_BYTES);
  for (let i = 0; i < 7; i++)
    if (!Number.isFinite(view.getFloat32(4 * i, true)))
      r.fail(i < 3 ? `root.position_m[${i}]` : `root.rotation[${i - 3}]`, 'not a finite number');
}

/**
 * A FRAME payload split (section 5, FRAME flag root): {root: {position_m: [x, y, z], rotation:
 * [x, y, z, w]} | null, draco: Uint8Array view}. Without the flag the whole payload is Draco. A
 * client shows world = rotation · p + position_m for each decoded position p (normals rotated).
 */
export function splitFramePayload(frame) {
  const p = frame.payload;
  if (!frame.root) return { root: null, draco: p };
  const v = new DataView(p.buffer, p.byteOffset, FRAME_ROOT_BYTES);
  const f = (i) => v.getFloat32(4 * i, true);
  return { root: { position_m: [f(0), f(1), f(2)], rotation: [f(3), f(4), f(5), f(6)] }, draco: p.subarray(FRAME_ROOT_BYTES) };
}

const DECODERS = {
  HELLO: (r) => ({
    protocol_version: r.u16('protocol_version'), roles: r.roles('roles'),
    capabilities: r.u32('capabilities'), token: r.str('token', MAX_TOKEN_BYTES),
    client_name: r.str('client_name', MAX_NAME_BYTES),
  }),
  WELCOME: (r) => ({
    protocol_version: r.u16('protocol_version'), roles: r.roles('roles'),
    session_id: r.u64('session_id'), capabilities: r.u32('capabilities'),
    server_time_us: r.u64('server_time_us'),
  }),
  ERROR: (r, flags) => ({
    closing: (flags & 0x01) !== 0, code: r.u16('code'), related_type: r.u8('related_type'),
    stream_id: r.u32('stream_id'), text: r.str('text', MAX_ERROR_TEXT_BYTES),
  }),
  PING: (r) => ({ send_us: r.u64('send_us') }),
  PONG: (r) => ({ ping_send_us: r.u64('ping_send_us'), receive_us: r.u64('receive_us'), send_us: r.u64('send_us') }),
  STATUS: (r) => ({ text: r.text('text', false) }),
  STREAM_LIST: (r) => {
    const count = r.u16('count');
    if (count * MIN_STREAM_RECORD_BYTES > r.remaining())
      r.fail('count', `${count} records need at least ${count * MIN_STREAM_RECORD_BYTES} bytes, ${r.remaining()} left`);
    const streams = [];
    for (let i = 0; i < count; i++) {
      r.record = `streams[${i}].`;
      streams.push(readStreamRecord(r));
    }
    r.record = '';
    return { streams };
  },
  STREAM_ADVERTISE: (r) => {
    r.record = 'stream.';
    const stream = readStreamRecord(r);
    r.record = '';
    return { stream };
  },
  STREAM_REMOVED: (r) => ({ stream_id: r.streamId('stream_id') }),
  SUBSCRIBE: (r, flags) => {
    const m = { want_stretch: (flags & 0x01) !== 0, want_normals: (flags & 0x02) !== 0, auto_lod: (flags & 0x04) !== 0 };
    r.streamRef(m);
    m.lod = r.u8('lod');
    m.options = flags & 0x08 ? readOptions(r) : 0;
    return m;
  },
  UNSUBSCRIBE: (r) => ({ stream_id: r.streamId('stream_id') }),
  KEYFRAME_REQUEST: (r) => ({ stream_id: r.streamId('stream_id') }),
  FRAME: (r, flags) => {
    const m = readFrameFields(r, flags, {});
    m.payload = r.rest();
    if (m.root) checkFrameRoot(r, m.payload);
    return m;
  },
  FRAME_ACK: (r, flags) => {
    const m = { stream_id: r.streamId('stream_id'), sequence: r.u64('sequence') };
    if (m.sequence === 0n) r.fail('sequence', '0; FRAME sequences start at 1');
    m.lod = r.u8('lod');
    if (m.lod >= MAX_LODS) r.fail('lod', `${m.lod}, expected 0..${MAX_LODS - 1}`);
    m.bytes = r.u32('bytes');
    m.decode_us = r.u32('decode_us');
    m.send_us = r.u64('send_us');
    m.frames = 0;  // flag counted: the FRAMEs received since the previous FRAME_ACK (0: not given)
    if (flags & 0x01) {
      m.frames = r.u16('frames');
      if (m.frames === 0) r.fail('frames', '0; a counted FRAME_ACK covers at least the FRAME it names');
    }
    return m;
  },
  PLAYBACK_CONTROL: (r) => ({
    stream_id: r.streamId('stream_id'), action: r.enumValue('action', ACTIONS), value: r.finiteF64('value'),
  }),
  PLAYBACK_STATE: (r, flags) => ({
    playing: (flags & 0x01) !== 0, loop: (flags & 0x02) !== 0, stream_id: r.streamId('stream_id'),
    speed: r.finiteF64('speed'), position_s: r.finiteF64('position_s'), duration_s: r.finiteF64('duration_s'),
  }),
  RECORD_CONTROL: (r) => ({
    stream_id: r.streamId('stream_id'), action: r.enumValue('action', RECORD_ACTIONS), name: r.str('name', MAX_NAME_BYTES),
  }),
  PUBLISH_SAMPLE: (r, flags) => {
    const m = {};
    r.streamRef(m);
    m.format = r.enumValue('format', FORMATS);
    const hasRoot = (flags & 0x01) !== 0;
    if (hasRoot && m.format !== 'angles') r.fail('flags', `has_root is defined for format angles only, not ${m.format}`);
    m.capture_us = r.u64('capture_us');
    r.fault = ErrorCode.bad_sample;
    if (m.format === 'json' || m.format === 'leap') {
      m.text = r.text('text', true);
    } else if (m.format === 'angles') {
      const count = r.jointCount(JOINT_ANGLES_BYTES, hasRoot ? ROOT_BYTES : 0);
      m.joints = [];
      for (let i = 0; i < count; i++) {
        const index = r.u16('joints.index');
        m.joints.push({ index, angles_rad: r.floats(3, `joints[${i}].angles_rad`) });
      }
      m.root = hasRoot ? { position_m: r.floats(3, 'root.position_m'), rotation: r.floats(4, 'root.rotation') } : null;
    } else {
      const count = r.jointCount(JOINT_POSE_BYTES, 0);
      m.joints = [];
      for (let i = 0; i < count; i++) {
        const index = r.u16('joints.index');
        const position_m = r.floats(3, `joints[${i}].position_m`);
        m.joints.push({ index, position_m, orientation: r.floats(4, `joints[${i}].orientation`) });
      }
    }
    return m;
  },
};

function checkEnvelope(b, h) {
  if (b.length - HEADER_BYTES !== h.payload_length)
    throw new ProtocolError(ErrorCode.malformed,
      `${typeLabel(h.type)}: payload_length ${h.payload_length}, ${b.length - HEADER_BYTES} bytes follow the header`);
  const name = TYPE_NAMES[h.type];
  if (name === undefined)
    throw new ProtocolError(ErrorCode.malformed, `header.type: ${hex2(h.type)} is not a message type of protocol v1`);
  const undefinedBits = h.flags & ~(DEFINED_FLAGS[h.type] ?? 0);
  if (undefinedBits)
    throw new ProtocolError(ErrorCode.malformed, `${name}.flags: ${hex2(h.flags)}: bits ${hex2(undefinedBits)} are not defined`);
  return name;
}

/** Decodes exactly one whole message (an ArrayBuffer or a typed array). Throws ProtocolError. */
export function decodeMessage(bytes) {
  const b = asBytes(bytes);
  const h = decodeHeader(b);
  const type = checkEnvelope(b, h);
  const r = new Reader(b.subarray(HEADER_BYTES), type);
  const body = DECODERS[type](r, h.flags);
  r.end();
  return { type, ...body };
}

// --- encoding -------------------------------------------------------------------------------
class Writer {
  constructor(capacity = 256) {
    this.b = new Uint8Array(capacity);
    this.view = new DataView(this.b.buffer);
    this.pos = 0;
  }
  room(n) {
    if (this.pos + n <= this.b.length) return;
    let size = this.b.length * 2;
    while (size < this.pos + n) size *= 2;
    const grown = new Uint8Array(size);
    grown.set(this.b.subarray(0, this.pos));
    this.b = grown;
    this.view = new DataView(grown.buffer);
  }
  u8(v, f) { checkInt(v, 0xff, f); this.room(1); this.b[this.pos++] = v; }
  u16(v, f) { checkInt(v, 0xffff, f); this.room(2); this.view.setUint16(this.pos, v, true); this.pos += 2; }
  u32(v, f) { checkInt(v, 0xffffffff, f); this.room(4); this.view.setUint32(this.pos, v, true); this.pos += 4; }
  u64(v, f) { this.room(8); this.view.setBigUint64(this.pos, toU64(v, f), true); this.pos += 8; }
  f32(v, f) { checkNumber(v, f); this.room(4); this.view.setFloat32(this.pos, v, true); this.pos += 4; }
  f64(v, f) { checkNumber(v, f); this.room(8); this.view.setFloat64(this.pos, v, true); this.pos += 8; }
  bytes(bytes) { this.room(bytes.length); this.b.set(bytes, this.pos); this.pos += bytes.length; }
  // A str: its limit is the decoder's to enforce (the peer's refusal names it); only a length
  // beyond u16 is cut, so the output stays well framed.
  str(s, f, maxBytes = 0xffff) {
    const bytes = truncateUtf8(encodeUtf8(s, f), maxBytes);
    this.u16(bytes.length, f);
    this.bytes(bytes);
  }
  text(s, f) { this.bytes(encodeUtf8(s, f)); }
  done() { return this.b.slice(0, this.pos); }
}

function checkInt(v, max, field) {
  if (!Number.isInteger(v) || v < 0 || v > max) throw new RangeError(`${field}: ${v} is not an integer in 0..${max}`);
}
function checkNumber(v, field) {
  if (typeof v !== 'number') throw new TypeError(`${field}: expected a number, got ${typeof v}`);
}
function toU64(v, field) {
  if (typeof v === 'number' && !Number.isSafeInteger(v)) throw new RangeError(`${field}: ${v} is not a safe integer; use a BigInt`);
  const big = BigInt(v);
  if (big < 0n || big > 0xffffffffffffffffn) throw new RangeError(`${field}: ${v} is outside u64`);
  return big;
}
function encodeUtf8(s, field) {
  if (typeof s !== 'string') throw new TypeError(`${field}: expected a string, got ${typeof s}`);
  return utf8Encoder.encode(s);
}
function truncateUtf8(bytes, maxBytes) {
  if (bytes.length <= maxBytes) return bytes;
  let end = maxBytes;
  while (end > 0 && (bytes[end] & 0xc0) === 0x80) end--;
  return bytes.subarray(0, end);
}
function enumCode(value, names, field) {
  const i = names.indexOf(value);
  if (i < 0) throw new TypeError(`${field}: ${JSON.stringify(value)} is not one of ${names.join(', ')}`);
  return i + 1;
}
const bit = (on, b) => (on ? b : 0);

function writeStreamRecord(w, s) {
  w.u32(s.stream_id, 'stream_id');
  w.u8(bit(s.has_stretch, 1) | bit(s.publisher_present, 2) | bit(s.recording, 4) | bit(s.root_frames, 8) |
       bit(Boolean(s.options), 0x10), 'flags');
  w.u8(enumCode(s.kind, KINDS, 'kind'), 'kind');
  w.u8(enumCode(s.state, STATES, 'state'), 'state');
  w.str(s.name, 'name');
  w.str(s.rig, 'rig');
  const lods = s.vertex_counts.slice(0, 0xff);
  w.u8(lods.length, 'lod_count');
  for (const n of lods) w.u32(n, 'vertex_counts');
  const origin = s.grid_origin_m;
  if (!Array.isArray(origin) || origin.length !== 3) throw new TypeError('grid_origin_m: expected [x, y, z]');
  for (const v of origin) w.f32(v, 'grid_origin_m');
  w.f32(s.grid_range_m, 'grid_range_m');
  w.u8(s.position_bits, 'position_bits');
  w.u8(s.compression_bits, 'compression_bits');
  w.u8(enumCode(s.delta_format, DELTA_FORMATS, 'delta_format'), 'delta_format');
  if (s.options) w.u32(s.options, 'options');
}

function writeFrameFields(w, m) {
  w.u32(m.stream_id, 'stream_id');
  w.u64(m.sequence, 'sequence');
  w.u8(m.lod, 'lod');
  w.u64(m.capture_us, 'capture_us');
  w.u64(m.receipt_us, 'receipt_us');
  w.u64(m.encode_done_us, 'encode_done_us');
  w.u32(m.dropped_since_last, 'dropped_since_last');
  w.u64(m.send_us, 'send_us');
}
const frameFlags = (m) => bit(m.keyframe, 1) | bit(m.stretch, 2) | bit(m.normals, 4) | bit(m.root, 8) | bit(m.ack, 16);

function writeJoints(w, joints, writeJoint) {
  const list = joints.slice(0, 0xffff);
  w.u16(list.length, 'joint_count');
  list.forEach(writeJoint);
}

// Each writes the payload and returns the flags byte.
const ENCODERS = {
  HELLO: (w, m) => {
    w.u16(m.protocol_version, 'protocol_version'); w.u8(m.roles, 'roles');
    w.u32(m.capabilities, 'capabilities'); w.str(m.token, 'token'); w.str(m.client_name, 'client_name');
    return 0;
  },
  WELCOME: (w, m) => {
    w.u16(m.protocol_version, 'protocol_version'); w.u8(m.roles, 'roles'); w.u64(m.session_id, 'session_id');
    w.u32(m.capabilities, 'capabilities'); w.u64(m.server_time_us, 'server_time_us');
    return 0;
  },
  ERROR: (w, m) => {
    w.u16(m.code, 'code'); w.u8(m.related_type, 'related_type'); w.u32(m.stream_id, 'stream_id');
    w.str(m.text, 'text', MAX_ERROR_TEXT_BYTES);  // a person's text: cut, not refused
    return bit(m.closing, 1);
  },
  PING: (w, m) => { w.u64(m.send_us, 'send_us'); return 0; },
  PONG: (w, m) => {
    w.u64(m.ping_send_us, 'ping_send_us'); w.u64(m.receive_us, 'receive_us'); w.u64(m.send_us, 'send_us');
    return 0;
  },
  STATUS: (w, m) => { w.text(m.text, 'text'); return 0; },
  STREAM_LIST: (w, m) => {
    const streams = m.streams.slice(0, 0xffff);
    w.u16(streams.length, 'count');
    for (const s of streams) writeStreamRecord(w, s);
    return 0;
  },
  STREAM_ADVERTISE: (w, m) => { writeStreamRecord(w, m.stream); return 0; },
  STREAM_REMOVED: (w, m) => { w.u32(m.stream_id, 'stream_id'); return 0; },
  SUBSCRIBE: (w, m) => {
    w.u32(m.stream_id, 'stream_id'); w.str(m.stream_name, 'stream_name'); w.u8(m.lod, 'lod');
    if (m.options) w.u32(m.options, 'options');
    return bit(m.want_stretch, 1) | bit(m.want_normals, 2) | bit(m.auto_lod, 4) | bit(Boolean(m.options), 8);
  },
  UNSUBSCRIBE: (w, m) => { w.u32(m.stream_id, 'stream_id'); return 0; },
  KEYFRAME_REQUEST: (w, m) => { w.u32(m.stream_id, 'stream_id'); return 0; },
  FRAME: (w, m) => { writeFrameFields(w, m); w.bytes(asBytes(m.payload)); return frameFlags(m); },
  FRAME_ACK: (w, m) => {
    w.u32(m.stream_id, 'stream_id'); w.u64(m.sequence, 'sequence'); w.u8(m.lod, 'lod');
    w.u32(m.bytes, 'bytes'); w.u32(m.decode_us, 'decode_us'); w.u64(m.send_us, 'send_us');
    if (!m.frames) return 0;
    w.u16(m.frames, 'frames');
    return 0x01;
  },
  PLAYBACK_CONTROL: (w, m) => {
    w.u32(m.stream_id, 'stream_id'); w.u8(enumCode(m.action, ACTIONS, 'action'), 'action'); w.f64(m.value, 'value');
    return 0;
  },
  PLAYBACK_STATE: (w, m) => {
    w.u32(m.stream_id, 'stream_id'); w.f64(m.speed, 'speed'); w.f64(m.position_s, 'position_s');
    w.f64(m.duration_s, 'duration_s');
    return bit(m.playing, 1) | bit(m.loop, 2);
  },
  RECORD_CONTROL: (w, m) => {
    w.u32(m.stream_id, 'stream_id'); w.u8(enumCode(m.action, RECORD_ACTIONS, 'action'), 'action'); w.str(m.name, 'name');
    return 0;
  },
  PUBLISH_SAMPLE: (w, m) => {
    w.u32(m.stream_id, 'stream_id'); w.str(m.stream_name, 'stream_name');
    w.u8(enumCode(m.format, FORMATS, 'format'), 'format'); w.u64(m.capture_us, 'capture_us');
    if (m.format === 'json' || m.format === 'leap') { w.text(m.text, 'text'); return 0; }
    if (m.format === 'angles') {
      writeJoints(w, m.joints, (j) => {
        w.u16(j.index, 'joints.index');
        for (const a of j.angles_rad) w.f32(a, 'joints.angles_rad');
      });
      if (m.root) {
        for (const p of m.root.position_m) w.f32(p, 'root.position_m');
        for (const q of m.root.rotation) w.f32(q, 'root.rotation');
        return 1;
      }
      return 0;
    }
    writeJoints(w, m.joints, (j) => {
      w.u16(j.index, 'joints.index');
      for (const p of j.position_m) w.f32(p, 'joints.position_m');
      for (const q of j.orientation) w.f32(q, 'joints.orientation');
    });
    return 0;
  },
};

function writeHeader(view, type, flags, payloadLength) {
  view.setUint8(0, MAGIC);
  view.setUint8(1, HEADER_VERSION);
  view.setUint8(2, type);
  view.setUint8(3, flags);
  view.setUint32(4, payloadLength, true);
}

/**
 * The bytes of a message (a new Uint8Array). Throws TypeError/RangeError for a value that has
 * no encoding (an unknown enumeration name, an integer out of its range); values over their
 * protocol limits are encoded faithfully and refused by the peer (section 10), except ERROR's
 * text, which is cut to MAX_ERROR_TEXT_BYTES at a code point.
 */
export function encodeMessage(message) {
  const type = MessageType[message.type];
  if (type === undefined) throw new TypeError(`type: ${JSON.stringify(message.type)} is not a message type`);
  const w = new Writer(message.type === 'FRAME' ? FRAME_HEADER_BYTES + asBytes(message.payload).length : 256);
  w.room(HEADER_BYTES);
  w.pos = HEADER_BYTES;
  const flags = ENCODERS[message.type](w, message);
  writeHeader(w.view, type, flags, w.pos - HEADER_BYTES);
  return w.done();
}

/**
 * The 57 bytes in front of a FRAME payload of `payloadSize` bytes: header + payload is the
 * whole message. `header` has FRAME's fields without `type` and `payload` (section 5: the
 * server shares one payload buffer between viewers and writes this per viewer).
 */
export function encodeFrameHeader(header, payloadSize) {
  checkInt(payloadSize, MAX_FRAME_PAYLOAD_BYTES, 'payloadSize');
  const w = new Writer(FRAME_HEADER_BYTES);
  w.pos = HEADER_BYTES;
  writeFrameFields(w, header);
  writeHeader(w.view, MessageType.FRAME, frameFlags(header), FRAME_HEADER_BYTES - HEADER_BYTES + payloadSize);
  return w.b;
}

/**
 * Sets the per-viewer fields (dropped_since_last at 45, send_us at 49) of an encoded FRAME
 * header in place: a viewer's copy of the header shared by every viewer of one encoded frame.
 */
export function setFrameViewerFields(header, droppedSinceLast, sendUs) {
  const b = asBytes(header);
  if (b.length < FRAME_HEADER_BYTES) throw new RangeError(`header: ${b.length} bytes, expected ${FRAME_HEADER_BYTES}`);
  checkInt(droppedSinceLast, 0xffffffff, 'dropped_since_last');
  const view = new DataView(b.buffer, b.byteOffset, FRAME_HEADER_BYTES);
  view.setUint32(45, droppedSinceLast, true);
  view.setBigUint64(49, toU64(sendUs, 'send_us'), true);
  return header;
}

// --- TCP framing (section 1), for node clients ------------------------------------------------
/**
 * Splits a byte stream into messages. push(chunk) returns the whole messages completed by that
 * chunk (Uint8Arrays, header included, each its own copy or a view of `chunk`); a framing error
 * throws ProtocolError and sticks (the start of the next message is unknown: close). Holds at
 * most one partial message, never more than maxMessageBytes.
 */
export class MessageReader {
  constructor(maxMessageBytes = MAX_FRAME_MESSAGE_BYTES) {
    if (maxMessageBytes < HEADER_BYTES) throw new RangeError('maxMessageBytes < 8');
    this.maxMessageBytes = maxMessageBytes;
    this.partial = new Uint8Array(0);  // the message being gathered, header first
    this.filled = 0;
    this.messageBytes = 0;             // its whole size once its header is in
    this.error = null;
  }
  get bufferedBytes() { return this.filled; }
  push(chunk) {
    if (this.error) throw this.error;
    const input = asBytes(chunk);
    const out = [];
    let at = 0;
    try {
      while (at < input.length) {
        if (this.filled === 0 && input.length - at >= HEADER_BYTES) {
          const h = decodeHeader(input.subarray(at), this.maxMessageBytes);
          if (input.length - at >= h.message_bytes) {  // whole within this chunk: a view
            out.push(input.subarray(at, at + h.message_bytes));
            at += h.message_bytes;
            continue;
          }
        }
        if (this.filled === 0) this.partial = new Uint8Array(HEADER_BYTES);
        const target = this.messageBytes || HEADER_BYTES;
        const take = Math.min(target - this.filled, input.length - at);
        this.partial.set(input.subarray(at, at + take), this.filled);
        this.filled += take;
        at += take;
        if (this.messageBytes === 0 && this.filled === HEADER_BYTES) {
          this.messageBytes = decodeHeader(this.partial, this.maxMessageBytes).message_bytes;
          const grown = new Uint8Array(this.messageBytes);
          grown.set(this.partial.subarray(0, HEADER_BYTES));
          this.partial = grown;
        }
        if (this.messageBytes !== 0 && this.filled === this.messageBytes) {
          out.push(this.partial);
          this.partial = new Uint8Array(0);
          this.filled = 0;
          this.messageBytes = 0;
        }
      }
    } catch (e) {
      this.error = new ProtocolError(e.code ?? ErrorCode.internal, `TCP stream: ${e.message}`);
      this.partial = new Uint8Array(0);
      this.filled = 0;
      throw this.error;
    }
    return out;
  }
}

// --- clocks (section 8) -----------------------------------------------------------------------
/** Now on this machine's clock, µs since the Unix epoch, as a BigInt. */
export function nowUs() {
  const ms = globalThis.performance?.timeOrigin !== undefined
    ? performance.timeOrigin + performance.now() : Date.now();
  return BigInt(Math.round(ms * 1000));
}

/**
 * Round trip and clock offset from a PONG answering our PING, read at t3Us (our clock):
 * rtt = (t3 - t0) - (t2 - t1), offset = ((t1 - t0) + (t2 - t3)) / 2 = answerer's clock - ours.
 * Returns {rtt_us, offset_us} as Numbers (small differences, exact).
 */
export function clockSample(pong, t3Us) {
  const t0 = BigInt(pong.ping_send_us), t1 = BigInt(pong.receive_us), t2 = BigInt(pong.send_us);
  const t3 = BigInt(t3Us);
  return { rtt_us: Number((t3 - t0) - (t2 - t1)), offset_us: Number(((t1 - t0) + (t2 - t3)) / 2n) };
}

// --- the stream's quantisation grid (section 5, "the grid") ---------------------------------
// The integer per-frame updates (delta_format from_keyframe) carry, per vertex in keyframe order,
// the change of the quantised values (qx, qy, qz[, qc]) since the keyframe: a Draco point cloud
// with one GENERIC int32 attribute of unique id 4 (DRACOLoader: attributeIDs {delta: 4},
// attributeTypes {delta: 'Int32Array'}). The arithmetic below is the C++ codec's
// (server/codec/frame_codec.h, GridQuantizer in draco_geometry.h) in binary32, bit for bit:
//   step = range / (2^bits - 1), p = q * step + origin, q = round((p - origin) * (2^bits - 1) / range),
// and for the stretch scalar the same on origin 0, range 1, compression_bits.
const f32 = Math.fround;

function gridAxes(grid) {
  const bits = grid.position_bits, cbits = grid.compression_bits;
  if (!Number.isInteger(bits) || bits < MIN_POSITION_BITS || bits > MAX_POSITION_BITS)
    throw new RangeError(`position_bits: ${bits}, expected ${MIN_POSITION_BITS}..${MAX_POSITION_BITS}`);
  if (!Number.isInteger(cbits) || cbits < MIN_COMPRESSION_BITS || cbits > MAX_COMPRESSION_BITS)
    throw new RangeError(`compression_bits: ${cbits}, expected ${MIN_COMPRESSION_BITS}..${MAX_COMPRESSION_BITS}`);
  const range = f32(grid.grid_range_m);
  if (!(Number.isFinite(range) && range > 0)) throw new RangeError('grid_range_m: expected a finite number > 0');
  const origin = grid.grid_origin_m;
  if (!origin || origin.length !== 3 || ![0, 1, 2].every((a) => Number.isFinite(origin[a])))
    throw new RangeError('grid_origin_m: expected three finite numbers');
  const axis = (o, r, b) => {
    const max = f32((2 ** b) - 1);
    return { origin: f32(o), step: f32(r / max), inverse: f32(max / r) };
  };
  return [axis(origin[0], range, bits), axis(origin[1], range, bits), axis(origin[2], range, bits),
    axis(0, 1, cbits)];
}

// lround of a binary32 product: half away from zero; values no grid point gives map to 0.
function requantise(value, ax) {
  const t = f32(f32(value - ax.origin) * ax.inverse);
  if (!(t > -1e9 && t < 1e9)) return 0;
  return t < 0 ? -Math.floor(-t + 0.5) : Math.floor(t + 0.5);
}

function vertexCountOf(positions, what) {
  if (positions.length % 3 !== 0) throw new RangeError(`${what}: ${positions.length} values, not 3 per vertex`);
  return positions.length / 3;
}

/**
 * The integers a client holds from a keyframe: per vertex q = (qx, qy, qz), and qc too when
 * `compression` (the keyframe's stretch scalars, one per vertex) is given. `positions` are the
 * keyframe's decoded positions (x, y, z per vertex, as DRACOLoader gives them); `grid` has the
 * stream record's grid_origin_m, grid_range_m, position_bits and compression_bits (a stream
 * record itself will do). Exact: a decoded position is a grid point. Returns an Int32Array of
 * 3 (or 4) values per vertex.
 */
export function keyframeQuantised(positions, grid, compression = null) {
  const axes = gridAxes(grid);
  const n = vertexCountOf(positions, 'positions');
  if (compression && compression.length !== n)
    throw new RangeError(`compression: ${compression.length} values, expected ${n} (one per vertex)`);
  const c = compression ? 4 : 3;
  const q = new Int32Array(n * c);
  for (let v = 0; v < n; v++) {
    for (let a = 0; a < 3; a++) q[v * c + a] = requantise(positions[3 * v + a], axes[a]);
    if (compression) q[v * c + 3] = requantise(compression[v], axes[3]);
  }
  return q;
}

/**
 * Applies a from_keyframe update: q + delta per value (int32, wrapping, as the C++ decoder),
 * then p = q * step + origin into `outPositions` (a Float32Array of 3 per vertex, e.g. the
 * keyframe geometry's position attribute array) and, when q has 4 values per vertex and
 * `outCompression` is given, the stretch scalar into it. `keyframeQ` comes from
 * keyframeQuantised() for the last keyframe and is not modified; `delta` is the update's int32
 * attribute (same length as keyframeQ). Throws RangeError when the lengths do not fit.
 */
export function applyDeltaFromKeyframe(keyframeQ, delta, grid, outPositions, outCompression = null) {
  const axes = gridAxes(grid);
  const n = vertexCountOf(outPositions, 'outPositions');
  if (n === 0 || keyframeQ.length % n !== 0 || (keyframeQ.length / n !== 3 && keyframeQ.length / n !== 4))
    throw new RangeError(`keyframeQ: ${keyframeQ.length} values for ${n} vertices, expected 3 or 4 per vertex`);
  const c = keyframeQ.length / n;
  if (delta.length !== keyframeQ.length)
    throw new RangeError(`delta: ${delta.length} values, expected ${keyframeQ.length} (${c} per vertex; a different keyframe?)`);
  if (outCompression && c === 4 && outCompression.length !== n)
    throw new RangeError(`outCompression: ${outCompression.length} values, expected ${n}`);
  for (let v = 0; v < n; v++) {
    for (let a = 0; a < 3; a++) {
      const q = (keyframeQ[v * c + a] + delta[v * c + a]) | 0;
      outPositions[3 * v + a] = f32(f32(f32(q) * axes[a].step) + axes[a].origin);
    }
    if (c === 4 && outCompression) {
      const q = (keyframeQ[v * c + 3] + delta[v * c + 3]) | 0;
      outCompression[v] = f32(f32(f32(q) * axes[3].step) + axes[3].origin);
    }
  }
  return outPositions;
}

// --- Meshopt updates (section 5, FRAME; capability meshopt_updates) ------------------------

export const MESHOPT_HEADER_BYTES = 18;
const MESHOPT_MAGIC = [0x48, 0x43, 0x4d, 0x4f]; // "HCMO"

/** True when a FRAME payload (after the root transform) starts with the meshopt magic. */
export function isMeshoptUpdate(payload) {
  return payload.length >= 4 && MESHOPT_MAGIC.every((b, i) => payload[i] === b);
}

/**
 * The 18-byte header of a meshopt update: {components, valueBytes, vertexCount,
 * referenceSequence (BigInt)}. Throws RangeError naming the field, as the C++ decoder refuses.
 */
export function readMeshoptUpdateHeader(payload) {
  if (payload.length < MESHOPT_HEADER_BYTES)
    throw new RangeError(`meshopt update: ${payload.length} bytes, the header needs ${MESHOPT_HEADER_BYTES}`);
  if (!isMeshoptUpdate(payload)) throw new RangeError('meshopt update: magic is not "HCMO"');
  const dv = new DataView(payload.buffer, payload.byteOffset, payload.byteLength);
  const h = {
    components: payload[4],
    valueBytes: payload[5],
    vertexCount: dv.getUint32(6, true),
    referenceSequence: dv.getBigUint64(10, true),
  };
  if (h.components !== 3 && h.components !== 4)
    throw new RangeError(`meshopt update: components ${h.components}, expected 3 or 4`);
  if (h.valueBytes !== 2 && h.valueBytes !== 4)
    throw new RangeError(`meshopt update: value_bytes ${h.valueBytes}, expected 2 or 4`);
  if (h.vertexCount === 0) throw new RangeError('meshopt update: vertex_count 0');
  return h;
}

/**
 * The fetch order of a keyframe (its triangle list `index`, keyframe order): the vertices in
 * the order the triangles first name them, then the ones no triangle names, in keyframe order.
 * Uint32Array: buffer vertex i is keyframe vertex order[i]. The same as the C++ codec's.
 */
export function meshoptFetchOrder(index, vertexCount) {
  const seen = new Uint8Array(vertexCount);
  const order = new Uint32Array(vertexCount);
  let next = 0;
  for (let i = 0; i < index.length; i++) {
    const v = index[i];
    if (v < vertexCount && !seen[v]) { seen[v] = 1; order[next++] = v; }
  }
  for (let v = 0; v < vertexCount; v++) if (!seen[v]) order[next++] = v;
  return order;
}

/**
 * Applies a meshopt update (its header already read and its reference chosen: `referenceQ`,
 * the q of the frame `header.referenceSequence` names, 3 or 4 values per vertex, not
 * modified): q = referenceQ + Δq into `outQ` (same length), and the positions (and stretch,
 * with 4 components and `outCompression`) as applyDeltaFromKeyframe writes them.
 * `decodeVertexBuffer` is npm meshoptimizer's MeshoptDecoder.decodeVertexBuffer (after its
 * `ready`). Throws RangeError when the counts do not fit and the decoder's Error for bytes it
 * refuses; `outQ` is then unspecified (decode into a scratch array).
 */
export function applyMeshoptUpdate(decodeVertexBuffer, payload, header, referenceQ, order, grid, outQ,
  outPositions, outCompression = null) {
  const n = order.length;
  const c = header.components;
  if (header.vertexCount !== n)
    throw new RangeError(`meshopt update: ${header.vertexCount} vertices, expected ${n} (the keyframe's vertex count); need a keyframe`);
  if (referenceQ.length !== n * c || outQ.length !== n * c)
    throw new RangeError(`meshopt update: ${c} components, expected ${referenceQ.length / n} (the keyframe's); need a keyframe`);
  const stride = 4 * header.valueBytes;
  const raw = new Uint8Array(n * stride);
  decodeVertexBuffer(raw, n, stride, payload.subarray(MESHOPT_HEADER_BYTES));
  const d = header.valueBytes === 2 ? new Int16Array(raw.buffer) : new Int32Array(raw.buffer);
  for (let i = 0; i < n; i++) {
    const s = order[i] * c;
    for (let k = 0; k < c; k++) outQ[s + k] = (referenceQ[s + k] + d[4 * i + k]) | 0;
  }
  const axes = gridAxes(grid);
  for (let v = 0; v < n; v++) {
    for (let a = 0; a < 3; a++) outPositions[3 * v + a] = f32(f32(f32(outQ[v * c + a]) * axes[a].step) + axes[a].origin);
    if (c === 4 && outCompression) outCompression[v] = f32(f32(f32(outQ[v * c + 3]) * axes[3].step) + axes[3].origin);
  }
  return outPositions;
}

/**
 * A viewer's meshopt-update state for one subscription, as the C++ FrameDecoder keeps it: the
 * q of the last keyframe and of the frame shown, their sequences (BigInt), the fetch order.
 * `decodeVertexBuffer`: npm meshoptimizer's MeshoptDecoder.decodeVertexBuffer (after `ready`).
 */
export class MeshoptUpdateDecoder {
  constructor(decodeVertexBuffer, grid) {
    this.decodeVertexBuffer = decodeVertexBuffer;
    this.grid = grid;
    this.keyframeQ = null;
  }

  /** A keyframe was decoded: `positions`, `stretch` (or null) and `index` as DRACOLoader gives them. */
  keyframe(sequence, positions, stretch, index) {
    this.keyframeQ = keyframeQuantised(positions, this.grid, stretch);
    this.currentQ = this.keyframeQ;
    this.nextQ = new Int32Array(this.keyframeQ.length);
    this.keyframeSequence = BigInt(sequence);
    this.currentSequence = this.keyframeSequence;
    this.vertexCount = positions.length / 3;
    this.order = meshoptFetchOrder(index, this.vertexCount);
    this.positions = new Float32Array(positions.length);
    this.stretch = stretch ? new Float32Array(this.vertexCount) : null;
  }

  /**
   * Applies the meshopt update of FRAME `sequence`; returns {positions, stretch|null} (arrays
   * reused by every update). Throws (and changes nothing) for a payload that does not fit the
   * keyframe or whose reference frame this viewer does not hold: the caller asks for a keyframe.
   */
  apply(sequence, payload) {
    if (!this.keyframeQ) throw new RangeError('meshopt update before any keyframe');
    const h = readMeshoptUpdateHeader(payload);
    let reference;
    if (h.referenceSequence === this.currentSequence) reference = this.currentQ;
    else if (h.referenceSequence === this.keyframeSequence) reference = this.keyframeQ;
    else throw new RangeError(`meshopt update: against frame ${h.referenceSequence}, this viewer holds keyframe ${this.keyframeSequence} and frame ${this.currentSequence}; need a keyframe`);
    if (this.nextQ === reference) this.nextQ = new Int32Array(reference.length);
    const positions = new Float32Array(this.positions.length);
    const stretch = this.stretch ? new Float32Array(this.stretch.length) : null;
    applyMeshoptUpdate(this.decodeVertexBuffer, payload, h, reference, this.order, this.grid, this.nextQ,
      positions, stretch);
    const done = this.nextQ;
    this.nextQ = this.currentQ === this.keyframeQ ? new Int32Array(done.length) : this.currentQ;
    this.currentQ = done;
    this.currentSequence = BigInt(sequence);
    this.positions = positions;
    this.stretch = stretch;
    return { positions, stretch };
  }
}
