// Decodes the payloads of frame_codec.h, for the command-line viewer, tests and benchmarks (the
// browser decodes the same bytes with DRACOLoader, and the meshopt updates with the npm
// `meshoptimizer` decoder).
//
// Safe for untrusted input: the bytes come from the network. Bytes that are not a well-formed
// payload of the expected kind give ParseError and leave the decoder's frame as it was; they
// never crash (tests/fuzz/fuzz_draco_decode.cpp, fuzz_meshopt_update.cpp). Draco sizes its buffers
// from counts in the bytes, so the header is checked first (DecodeLimits; only what our encoder
// writes passes). Well-formed Draco bytes from someone else may still decode to garbage geometry
// (finite or not): that is the caller's to judge.
#pragma once

#include <cstddef>
#include <cstdint>
#include <glm/vec3.hpp>
#include <span>
#include <vector>

#include "codec/frame_codec.h"
#include "core/status.h"

namespace handcast {

// One frame as a client holds it, in keyframe order.
struct DecodedFrame {
  std::vector<glm::vec3> positions_m;
  std::vector<glm::vec3> normals;      // the keyframe's; empty when it had none
  std::vector<float> compression;      // empty when the stream does not send it
  std::vector<std::uint32_t> indices;  // 3 per triangle, from the keyframe

  std::size_t vertex_count() const { return positions_m.size(); }
  std::size_t triangle_count() const { return indices.size() / 3; }
};

// A keyframe claiming more is refused before Draco allocates for it (the hand at level 4 has
// ~300k vertices). Delta frames must claim exactly the keyframe's vertex count.
struct DecodeLimits {
  std::size_t max_vertices = std::size_t{1} << 20;
  std::size_t max_triangles = std::size_t{1} << 21;
};

// Decodes a keyframe (a Draco mesh with POSITION x3, optional NORMAL x3, optional GENERIC x1)
// into `out` (every vector replaced). ParseError for anything else or beyond `limits`.
Status DecodeKeyframe(std::span<const std::uint8_t> bytes, DecodedFrame& out,
                      const DecodeLimits& limits = {});

// Decodes a kPositions delta frame (a Draco point cloud, POSITION x3, optional GENERIC x1) over
// `positions_m`, whose size must be the payload's point count (the keyframe's vertex count).
// When the payload has the compression scalar and `compression` is non-empty (same size), it
// is written too; `has_compression` (optional) says whether the payload had it. The integer
// formats need the state FrameDecoder keeps and are refused here. On error the outputs may be
// partly written (FrameDecoder decodes into scratch buffers, so its frame stays whole).
Status DecodeDelta(std::span<const std::uint8_t> bytes, std::span<glm::vec3> positions_m,
                   std::span<float> compression, bool* has_compression = nullptr);

// A client's decoding state: the last keyframe, updated by delta frames. The payload kind is
// read from the Draco header (mesh: keyframe, point cloud: delta) and the delta format from its
// attributes. The integer delta formats need the stream's quantisation (box, position_bits,
// compression_bits of its FrameCodecOptions; the protocol carries them).
class FrameDecoder {
 public:
  explicit FrameDecoder(const DecodeLimits& limits = {}) : limits_(limits) {}
  explicit FrameDecoder(const FrameCodecOptions& stream, const DecodeLimits& limits = {})
      : limits_(limits), stream_(stream), has_stream_(true) {
    stream_.box = stream.box.RoundedForDraco();
  }

  // Fails with ParseError for bytes that are not a payload, a delta frame before any keyframe,
  // a delta frame whose point count or components do not fit the keyframe, or an integer delta
  // frame without the stream's quantisation. A failed decode leaves frame() as it was; after a
  // failed kFromPrevious delta the chain is broken and a keyframe is needed (needs_keyframe()).
  //
  // `sequence`: the FRAME's sequence. A meshopt update (frame_codec.h, meshopt_update.h) names the
  // frame it is against by sequence; it applies only when that is the last keyframe decoded or
  // the frame decoded just before, else it is refused (ParseError, "need a keyframe") and
  // nothing changes, as for a vertex count or component count that does not fit the keyframe.
  StatusOr<PayloadKind> Decode(std::span<const std::uint8_t> bytes, std::uint64_t sequence = 0);
  // A FRAME's payload: with `root` (the FRAME's flag), the root transform (frame_codec.h) and
  // then the Draco bytes; frame() is then the mesh where the root puts it (positions and
  // normals), local_frame() as decoded. Without, the same as Decode().
  StatusOr<PayloadKind> DecodeFramePayload(std::span<const std::uint8_t> payload, bool root,
                                           std::uint64_t sequence = 0);

  // The transport saw a gap in sequence numbers (a payload carries none): kFromPrevious deltas
  // are refused until the next keyframe.
  void NoteFrameLost() { chain_broken_ = true; }

  bool has_keyframe() const { return has_keyframe_; }
  bool needs_keyframe() const { return !has_keyframe_ || chain_broken_; }
  const DecodedFrame& frame() const { return rooted_ ? world_ : frame_; }
  const DecodedFrame& local_frame() const { return frame_; }
  const FrameRoot& root() const { return root_; }

 private:
  // frame_ (local): a Draco payload, or a meshopt update.
  StatusOr<PayloadKind> DecodeDraco(std::span<const std::uint8_t> bytes, std::uint64_t sequence);
  StatusOr<PayloadKind> DecodeMeshopt(std::span<const std::uint8_t> bytes, std::uint64_t sequence);
  void ShowQuantised();  // frame_ from current_q_
  DecodeLimits limits_;
  FrameCodecOptions stream_;
  bool has_stream_ = false;
  bool has_keyframe_ = false;
  bool chain_broken_ = false;
  DecodedFrame frame_;
  bool rooted_ = false;
  FrameRoot root_;
  DecodedFrame world_;    // frame_ placed by root_
  DecodedFrame scratch_;  // a keyframe decodes here first, so an error keeps frame_
  std::vector<glm::vec3> delta_positions_;
  std::vector<float> delta_compression_;
  // Integer formats: q per vertex and component (3, or 4 with the compression scalar).
  int components_ = 0;
  std::vector<std::int32_t> keyframe_q_, current_q_, next_q_;
  // The sequences of the last keyframe and of the frame frame_ holds; the meshopt fetch order
  // of the keyframe (made on the first meshopt update after it) and its scratch.
  std::uint64_t keyframe_sequence_ = 0, current_sequence_ = 0;
  std::vector<std::uint32_t> fetch_order_;
  std::vector<std::uint8_t> meshopt_scratch_;
};

}  // namespace handcast
