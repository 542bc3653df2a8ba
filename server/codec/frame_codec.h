// The wire format of encoded frames and the settings both ends agree on. Draco is used in this
// module and nowhere else; nothing of it shows in this header or in frame_encoder.h /
// frame_decoder.h.
//
// A stream sends two kinds of payload, both plain Draco bitstreams (Draco 1.5.5, readable by
// Google's `draco_decoder` and by three.js DRACOLoader / npm draco3d 1.5.x):
//
//  * Keyframe: a Draco triangle mesh (edgebreaker by default) with
//      POSITION  float x3, quantised to `position_bits` on the stream's fixed QuantizationBox,
//      NORMAL    float x3, octahedral, `normal_bits` (optional; a stream's keyframes carry none
//                by default, StreamSettings::codec, since clients compute normals),
//      GENERIC   float x1, the compression (stretch) map in [0, 1], quantised to
//                `compression_bits` on [0, 1] (optional; it is the only GENERIC attribute).
//    Edgebreaker renumbers the vertices. The order a client gets when it decodes the keyframe
//    ("keyframe order") is the order of every later delta frame.
//
//  * Delta frame (between keyframes): a Draco point cloud, sequential encoding (the point order
//    is kept), one point per keyframe vertex in keyframe order. Connectivity and normals are
//    not sent: a client keeps the keyframe's triangles and normals (or recomputes normals).
//    Three formats (FrameCodecOptions::delta_format), told apart by their attributes:
//      kPositions     POSITION float x3 (same bits, same box as the keyframe) and, when the
//                     stream sends it, the GENERIC float x1 compression scalar. Self-contained:
//                     DRACOLoader gives metres directly.
//      kFromPrevious  one GENERIC int32 attribute, unique id 3, with C = 3 components (4 with
//                     the compression scalar): per point the change of the quantised values
//                     (qx, qy, qz[, qc]) since the previous frame sent (keyframe or delta).
//      kFromKeyframe  the same with unique id 4: the change since the last keyframe.
//  * Meshopt update (FrameCodecOptions::meshopt_updates; PROTOCOL.md section 5, FRAME): not
//    Draco, beside the stream's delta format for clients that ask for it (capability
//    meshopt_updates): the same integer change (qx, qy, qz[, qc]) against a reference frame
//    the viewer holds — the frame just before it, or the last keyframe — named by its FRAME
//    sequence, coded with meshoptimizer's vertex codec (meshopt_update.h has the layout).
//    The chained one (against the frame before) is what a viewer that got every frame
//    decodes; the one against the keyframe is made only for a viewer that skipped one.
//    For the integer formats a client holds q per vertex: from a keyframe,
//    q = round((p − origin) / step) per axis (exact: Draco decoded p = origin + q·step) and
//    qc = round(c · (2^compression_bits − 1)); then q += Δq per delta frame and
//    p = origin + q·step, c = qc / (2^compression_bits − 1), with step as in QuantizationBox.
// Both payloads quantise positions on the same grid, fixed per stream: a vertex that does not
// move decodes to the same float in every frame (no jitter), and a keyframe and the delta
// frames after it agree exactly.
#pragma once

#include <cstddef>
#include <cstdint>
#include <glm/gtc/quaternion.hpp>
#include <glm/vec3.hpp>
#include <span>
#include <vector>

#include "core/status.h"

namespace handcast {

// An axis-aligned cube [origin_m, origin_m + range_m]^3 in the mesh's frame (metres). Draco's
// explicit quantisation takes one range for all three axes. A position is stored as the integer
// q = round((p − origin) / step) per axis, step = range_m / (2^bits − 1); the decoded value is
// origin + q·step, within step / 2 of the input. Positions outside the cube are clamped to it.
// Draco keeps the origin and range as 6-decimal text in its options (std::to_string, then
// strtof / atof), so the grid it uses is the box rounded to micrometres: RoundedForDraco()
// gives that box, the encoder and decoder use it, and the helpers below return it.
struct QuantizationBox {
  glm::vec3 origin_m{0.0f};
  float range_m = 0.0f;

  float StepM(int bits) const { return range_m / static_cast<float>((1u << bits) - 1u); }
  bool Contains(const glm::vec3& p) const;
  // The box Draco actually quantises on (idempotent).
  QuantizationBox RoundedForDraco() const;
};

// The cube centred on the bounding box of `positions_m` whose side is the box's longest side
// plus 2·margin_m: with margin_m the furthest any vertex may move out of its rest box (the rig's
// reach, plus wrinkle height), every frame stays inside. Fails for no positions, a non-finite
// position, or a negative margin.
StatusOr<QuantizationBox> QuantizationBoxAround(std::span<const glm::vec3> positions_m,
                                                float margin_m);

// The cube centred on `centre_m` with half-side `radius_m`: everything within radius_m of the
// centre (for a rig posed about its root, the root and the largest rest distance from it, grown
// by how far the root itself may travel). Fails for a non-finite centre or radius_m ≤ 0.
StatusOr<QuantizationBox> QuantizationBoxForReach(const glm::vec3& centre_m, float radius_m);

enum class KeyframeMethod {
  kEdgebreaker,  // Draco's connectivity compression; renumbers vertices (speeds 0–10)
  kSequential,   // Draco's sequential mesh encoding; keeps the order, many times the bytes
};

enum class PayloadKind { kKeyframe, kDelta };

enum class DeltaFormat { kPositions, kFromPrevious, kFromKeyframe };

// Root frames (PROTOCOL.md section 5, FRAME flag `root`): the mesh is encoded in the frame of
// the hand's root (the rig's model space before the sample's root motion), so the stream's box
// only has to hold the hand about its wrist, wherever the hand is; the payload starts with the
// root transform, and a client shows  world = rotation · p + position_m  for every decoded
// position p (normals: rotation · n). 28 bytes, little-endian: f32 x3 position_m, f32 x4
// rotation (x, y, z, w).
struct FrameRoot {
  glm::vec3 position_m{0.0f};
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
  glm::vec3 Apply(const glm::vec3& p) const { return rotation * p + position_m; }
};
inline constexpr std::size_t kFrameRootBytes = 28;
void AppendFrameRoot(const FrameRoot& root, std::vector<std::uint8_t>& out);
// ParseError for fewer than 28 bytes, a non-finite number or a rotation whose norm is not 1
// within 1e-3 (it is then normalised).
StatusOr<FrameRoot> ReadFrameRoot(std::span<const std::uint8_t> payload);

// Per-stream settings (issue 4: bits, speed, keyframe interval and level of detail are stream
// settings; the interval and level live with the stream, the rest here).
struct FrameCodecOptions {
  QuantizationBox box;  // required (range_m ≥ 0.1 mm); fixed for the encoder's life
  // The stream's FRAMEs are root frames (above): the box is about the rig's root, in its frame.
  // Not the encoder's business (it encodes what it is given); the stream and its record use it.
  bool root_frames = true;
  int position_bits = 14;    // 8..24
  bool normals = true;       // keyframes carry NORMAL
  int normal_bits = 10;      // 6..16, octahedral
  bool compression = false;  // keyframes and delta frames carry the compression scalar
  int compression_bits = 8;  // 4..16, on [0, 1]
  KeyframeMethod keyframe_method = KeyframeMethod::kEdgebreaker;
  // Draco encoding speed 0 (smallest) .. 10 (fastest). Chosen by bench_codec: 5, 6 and 7 give
  // the same bytes and 6 and 7 encode faster than 5; 8–10 are bigger and no faster
  // (docs/performance.md).
  int keyframe_speed = 7;
  // Chosen by bench_codec (the table in docs/performance.md): in bytes kFromKeyframe is well
  // below kPositions and above kFromPrevious, and the three take about the same time to encode.
  // It is the one within the bytes-per-vertex goal that needs no chain: every delta decodes
  // with the last keyframe alone, so a viewer may skip frames, and a late joiner or a viewer
  // that fell behind gets the cached keyframe bytes (Stream::Tick; no keyframe encoded on
  // demand). Its size grows with the distance from the keyframe. kFromPrevious is the
  // smallest where viewers drop nothing. The client learns the grid (box, position_bits,
  // compression_bits) and the format from the stream record (protocol/PROTOCOL.md section 5).
  DeltaFormat delta_format = DeltaFormat::kFromKeyframe;
  int delta_speed = 10;  // Draco speed for the delta point cloud
  // Integer formats: Draco's difference prediction between consecutive points (smaller, a bit
  // slower) or none.
  bool delta_prediction = true;
  // The encoder also makes meshopt updates (FrameEncoder::EncodeMeshoptUpdate), whatever
  // delta_format is. Needs position_bits and compression_bits ≤ 15 for 2-byte changes (else
  // 4-byte ones, larger).
  bool meshopt_updates = false;
};

// The options' own consistency (ranges above, a finite box with range_m > 0).
Status ValidateFrameCodecOptions(const FrameCodecOptions& options);

}  // namespace handcast
