// Test helpers: the vector files, hex, and a vector's JSON description as the codec's message
// object (PROTOCOL.md section 12: u64 strings become BigInt, payload_hex a Uint8Array, and f32
// fields the float32 value the JSON number rounds to).
import { readFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const vectorsDir = join(dirname(fileURLToPath(import.meta.url)), '..', '..', 'vectors');

export function loadVectors(file) {
  return JSON.parse(readFileSync(join(vectorsDir, file), 'utf8')).vectors;
}

export function fromHex(hex) {
  const out = new Uint8Array(hex.length / 2);
  for (let i = 0; i < out.length; i++) out[i] = parseInt(hex.substr(2 * i, 2), 16);
  return out;
}

export function toHex(bytes) {
  return Array.from(bytes, (b) => b.toString(16).padStart(2, '0')).join('');
}

const U64_FIELDS = new Set(['session_id', 'server_time_us', 'send_us', 'ping_send_us', 'receive_us',
  'sequence', 'capture_us', 'receipt_us', 'encode_done_us']);

export function expectedMessage(description) {
  const m = structuredClone(description);
  for (const key of Object.keys(m)) if (U64_FIELDS.has(key)) m[key] = BigInt(m[key]);
  if (m.type === 'FRAME_ACK') m.frames ??= 0;
  if (m.type === 'FRAME') m.ack ??= false;
  if (m.type === 'SUBSCRIBE') m.options ??= 0;
  if (m.type === 'FRAME') {
    m.payload = fromHex(m.payload_hex);
    delete m.payload_hex;
  }
  const f32 = (a) => a.map(Math.fround);
  for (const j of m.joints ?? []) {
    for (const k of ['angles_rad', 'position_m', 'orientation']) if (j[k]) j[k] = f32(j[k]);
  }
  if (m.type === 'PUBLISH_SAMPLE' && m.root) m.root = { position_m: f32(m.root.position_m), rotation: f32(m.root.rotation) };
  for (const s of [...(m.streams ?? []), ...(m.stream ? [m.stream] : [])]) {
    s.grid_origin_m = f32(s.grid_origin_m);
    s.grid_range_m = Math.fround(s.grid_range_m);
    s.options ??= 0;
  }
  return m;
}
