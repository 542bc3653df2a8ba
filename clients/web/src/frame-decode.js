// FRAME payloads to vertex data: the one place in the viewer that knows the payload formats of
// server/codec/frame_codec.h. Both kinds are plain Draco, decoded by three's DRACOLoader (one
// loader, one worker, for the page's life; the worker keeps frames in order).
//
//  * keyframe: a Draco mesh with POSITION, NORMAL (optional) and the GENERIC compression scalar
//    (optional; the only GENERIC attribute). Its vertex order ("keyframe order") is the order of
//    every delta frame until the next keyframe.
//  * delta, format kPositions: a Draco point cloud, POSITION (+ the GENERIC scalar), one point
//    per keyframe vertex in keyframe order.
//
// The integer delta formats (kFromKeyframe: GENERIC int32, unique id 4, the change of the
// quantised values since the keyframe) need the stream's quantisation grid, which the stream
// record (`stream`, passed to both functions) is to carry: they plug in here, in decodeKeyframe
// (keep the keyframe's quantised values, keyframeQuantised) and decodeDelta (decode unique id 4
// as Int32Array with useUniqueIDs, then applyDeltaFromKeyframe into positions and stretch).
// Nothing outside this file changes.
import { LinearSRGBColorSpace } from 'three';

// Attributes looked up by Draco attribute type (useUniqueIDs false); a missing one is skipped.
const KEYFRAME_TASK = {
  attributeIDs: { position: 'POSITION', normal: 'NORMAL', stretch: 'GENERIC' },
  attributeTypes: { position: 'Float32Array', normal: 'Float32Array', stretch: 'Float32Array' },
  useUniqueIDs: false,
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
export async function decodeKeyframe(loader, payload, stream) {
  const g = await loader.decodeGeometry(ownBuffer(payload), KEYFRAME_TASK);
  try {
    const positions = take(g, 'position');
    if (!positions || !g.index) throw new Error('keyframe: not a Draco mesh with POSITION');
    return {
      vertexCount: positions.length / 3,
      index: g.index.array,
      positions,
      normals: take(g, 'normal'),
      stretch: take(g, 'stretch'),
    };
  } finally {
    g.dispose();
  }
}

/**
 * Decodes a delta payload over the keyframe it belongs to (the result of decodeKeyframe).
 * Returns {positions, stretch|null}, each with one entry per keyframe vertex.
 */
export async function decodeDelta(loader, payload, keyframe, stream) {
  const g = await loader.decodeGeometry(ownBuffer(payload), POSITIONS_DELTA_TASK);
  try {
    const positions = take(g, 'position');
    if (!positions)
      throw new Error('delta frame without POSITION: an integer per-frame format this viewer does not decode yet');
    if (positions.length !== keyframe.vertexCount * 3)
      throw new Error(`delta frame: ${positions.length / 3} points, the keyframe has ${keyframe.vertexCount} vertices`);
    const stretch = take(g, 'stretch');
    return { positions, stretch: stretch && stretch.length === keyframe.vertexCount ? stretch : null };
  } finally {
    g.dispose();
  }
}
