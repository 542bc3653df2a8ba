// FRAME payloads to vertex data: the one place in the viewer that knows the payload formats of
// server/codec/frame_codec.h and server/codec/meshopt_update.h. Keyframes and the Draco updates
// are plain Draco, decoded by three's DRACOLoader (one loader, one worker, for the page's life;
// the worker keeps frames in order); meshopt updates decode in the page.
//
//  * keyframe: a Draco mesh with POSITION, NORMAL (optional) and the GENERIC compression scalar
//    (optional; the only GENERIC attribute). Its vertex order ("keyframe order") is the order of
//    every delta frame until the next keyframe.
//  * delta, format kPositions: a Draco point cloud, POSITION (+ the GENERIC scalar), one point
//    per keyframe vertex in keyframe order.
//
//  * delta, format from_keyframe (the server's default, said by the stream record's
//    delta_format): a Draco point cloud with one GENERIC int32 attribute, unique id 4, of 3
//    values per point (4 with the stretch scalar): the change of the quantised values since the
//    keyframe. The keyframe's quantised values are kept (keyframeQuantised, on the record's grid)
//    and each update applied to them (applyDeltaFromKeyframe): the protocol module does the
//    arithmetic, bit for bit as the C++ decoder.
//
//  * meshopt update (capability meshopt_updates, PROTOCOL.md section 5; not Draco, it starts
//    "HCMO"): the same integer change against the keyframe or the frame decoded just before,
//    decoded with npm meshoptimizer's MeshoptDecoder (synchronous, WebAssembly in the page) by
//    the protocol module's MeshoptUpdateDecoder. Every one must be applied, in order: main.js
//    never drops one (a skipped one would break the chain the server counts on).
//
// decodeDelta says which kind each update was (`kind`): 'meshopt_chained' (against the frame
// decoded just before), 'meshopt_keyframe' (against the keyframe: the server's fallback for a
// viewer that skipped a frame or got the keyframe since) or 'draco' (the record's delta_format).
import { LinearSRGBColorSpace } from 'three';
import { MeshoptDecoder } from 'meshoptimizer/decoder';
import {
  MeshoptUpdateDecoder, applyDeltaFromKeyframe, isMeshoptUpdate, keyframeQuantised, readMeshoptUpdateHeader,
} from '../../../protocol/js/handcast-protocol.mjs';

export { isMeshoptUpdate };

// Attributes looked up by Draco attribute type (useUniqueIDs false); a missing one is skipped.
const KEYFRAME_TASK = {
  attributeIDs: { position: 'POSITION', normal: 'NORMAL', stretch: 'GENERIC' },
  attributeTypes: { position: 'Float32Array', normal: 'Float32Array', stretch: 'Float32Array' },
  useUniqueIDs: false,
  vertexColorSpace: LinearSRGBColorSpace,
};
const FROM_KEYFRAME_DELTA_TASK = {
  attributeIDs: { delta: 4 },
  attributeTypes: { delta: 'Int32Array' },
  useUniqueIDs: true,
  vertexColorSpace: LinearSRGBColorSpace,
};
const POSITIONS_DELTA_TASK = {
  attributeIDs: { position: 'POSITION', stretch: 'GENERIC' },
  attributeTypes: { position: 'Float32Array', stretch: 'Float32Array' },
  useUniqueIDs: false,
  vertexColorSpace: LinearSRGBColorSpace,
};

// DRACOLoader transfers the buffer to its worker, so it gets its own copy of the payload (a
// view of the WebSocket message).
const ownBuffer = (payload) => payload.slice().buffer;

function take(geometry, name) {
  const a = geometry.getAttribute(name);
  return a ? a.array : null;
}

/**
 * Decodes a keyframe payload of `stream` (its record). Returns {vertexCount, index (Uint32Array), positions, normals|null,
 * stretch|null} (Float32Arrays, keyframe order).
 */
export async function decodeKeyframe(loader, payload, stream, sequence = 0n) {
  await MeshoptDecoder.ready;  // the updates after this keyframe decode synchronously
  const g = await loader.decodeGeometry(ownBuffer(payload), KEYFRAME_TASK);
  try {
    const positions = take(g, 'position');
    if (!positions || !g.index) throw new Error('keyframe: not a Draco mesh with POSITION');
    const stretch = take(g, 'stretch');
    const kf = {
      vertexCount: positions.length / 3,
      index: g.index.array,
      positions,
      normals: take(g, 'normal'),
      stretch,
      q: null,
    };
    if (stream && stream.delta_format === 'from_keyframe') {
      kf.q = keyframeQuantised(positions, stream, stretch);
      // The arrays each update is written into (one pair per keyframe, not per frame).
      kf.outPositions = new Float32Array(positions.length);
      kf.outStretch = stretch ? new Float32Array(stretch.length) : null;
      kf.meshopt = new MeshoptUpdateDecoder(MeshoptDecoder.decodeVertexBuffer, stream);
      kf.meshopt.keyframe(sequence, positions, stretch, g.index.array);
    }
    return kf;
  } finally {
    g.dispose();
  }
}

/**
 * Decodes a delta payload over the keyframe it belongs to (the result of decodeKeyframe).
 * Returns {positions, stretch|null, kind}: one entry per keyframe vertex; kind as above.
 */
export async function decodeDelta(loader, payload, keyframe, stream, sequence = 0n) {
  if (isMeshoptUpdate(payload)) {
    if (!keyframe.meshopt) throw new Error('meshopt update in a stream that is not from_keyframe');
    // Against the keyframe (what the first update after one always is) or the frame before; a
    // header the codec refuses throws here, naming the field.
    const ref = readMeshoptUpdateHeader(payload).referenceSequence;
    const kind = ref === keyframe.meshopt.keyframeSequence ? 'meshopt_keyframe' : 'meshopt_chained';
    return { ...keyframe.meshopt.apply(sequence, payload), kind };
  }
  if (keyframe.q) return { ...(await decodeFromKeyframe(loader, payload, keyframe, stream)), kind: 'draco' };
  const g = await loader.decodeGeometry(ownBuffer(payload), POSITIONS_DELTA_TASK);
  try {
    const positions = take(g, 'position');
    if (!positions)
      throw new Error('delta frame without POSITION: not the float per-frame format this stream announced');
    if (positions.length !== keyframe.vertexCount * 3)
      throw new Error(`delta frame: ${positions.length / 3} points, the keyframe has ${keyframe.vertexCount} vertices`);
    const stretch = take(g, 'stretch');
    return { positions, stretch: stretch && stretch.length === keyframe.vertexCount ? stretch : null, kind: 'draco' };
  } finally {
    g.dispose();
  }
}

async function decodeFromKeyframe(loader, payload, keyframe, stream) {
  const g = await loader.decodeGeometry(ownBuffer(payload), FROM_KEYFRAME_DELTA_TASK);
  try {
    const delta = take(g, 'delta');
    if (!delta) throw new Error('delta frame without the from_keyframe attribute (GENERIC int32, unique id 4)');
    applyDeltaFromKeyframe(keyframe.q, delta, stream, keyframe.outPositions, keyframe.outStretch);
    return { positions: keyframe.outPositions, stretch: keyframe.outStretch };
  } finally {
    g.dispose();
  }
}
