// Encodes one stream's frames at one level of detail (frame_codec.h describes the payloads).
//
// Prepare once per (stream, level of detail, topology) with Create(); every frame call
// EncodeKeyframe() or EncodeDelta(). Create() also learns the keyframe order: it encodes a probe
// keyframe with the same topology, attribute set and encoder settings, whose positions hold each
// vertex's source index (10 bits per axis, quantised losslessly), decodes it with Draco's own
// decoder and reads the indices back (decoded_to_source()). Draco's renumbering depends on the
// connectivity and the attribute set only, never on the values (an extra attribute does change
// it: a probe with an added GENERIC index attribute decoded in another order at speed 0), so
// every later keyframe decodes in the probe's order; the codec tests check it at every speed and
// attribute set on real hand frames. Draco 1.5.5 has no public API that gives the order itself.
//
// State between frames (the integer delta formats, frame_codec.h): the quantised values of the
// last keyframe and of the last frame sent live in this object. A delta frame in
// kFromPrevious applies on top of the frame encoded just before it, so every viewer must have
// decoded that one (a viewer that skipped a frame needs a keyframe); a kFromKeyframe delta
// needs only the last keyframe. EncodeKeyframe() resets both references. Meshopt updates
// (options().meshopt_updates) keep their own chain: each names the sequence of the frame it is
// against (the last keyframe, or the last meshopt update or keyframe before it), so a decoder
// refuses one it cannot apply.
//
// Allocation: our side allocates nothing per frame once `out` has grown to its largest size
// (Draco's attribute buffers, the encoder and its output buffer are made in Create() and
// reused). Draco's encoder itself allocates inside every encode (quantised copies of the
// attributes, prediction and entropy-coder buffers), keyframes far more than delta frames;
// bench_codec counts them (figures in docs/performance.md).
//
// Not thread-safe: one encoder per stream and level, used from one thread at a time.
#pragma once

#include <cstddef>
#include <cstdint>
#include <glm/vec3.hpp>
#include <memory>
#include <span>
#include <vector>

#include "codec/frame_codec.h"
#include "core/status.h"

namespace handcast {

class FrameEncoder {
 public:
  // `indices`: 3 per triangle into [0, vertex_count). Fails with InvalidArgument for bad options,
  // an index count not a multiple of 3, an index out of range, no triangles, or more than 2^28
  // vertices; with Internal if Draco refuses the topology (every triangle degenerate).
  static StatusOr<FrameEncoder> Create(const FrameCodecOptions& options,
                                       std::span<const std::uint32_t> indices,
                                       std::size_t vertex_count);

  FrameEncoder(FrameEncoder&&) noexcept;
  FrameEncoder& operator=(FrameEncoder&&) noexcept;
  FrameEncoder(const FrameEncoder&) = delete;
  FrameEncoder& operator=(const FrameEncoder&) = delete;
  ~FrameEncoder();

  const FrameCodecOptions& options() const { return options_; }
  std::size_t source_vertex_count() const { return source_vertex_count_; }
  // Vertices a client gets from a keyframe, and points in every delta frame. Equal to
  // source_vertex_count() for a manifold mesh with no unused vertices; Draco drops vertices on
  // no (non-degenerate) triangle and splits non-manifold ones, and this says so.
  std::size_t decoded_vertex_count() const { return decoded_to_source_.size(); }
  std::size_t triangle_count() const { return triangle_count_; }
  // Keyframe order: decoded vertex i is source vertex decoded_to_source()[i].
  std::span<const std::uint32_t> decoded_to_source() const { return decoded_to_source_; }

  // Writes a keyframe to `out` (resized; its capacity is reused). `positions_m` has
  // source_vertex_count() entries; `normals` too when options().normals, else empty (zero or
  // non-finite normals are sent as +z); `compression` too when options().compression, else
  // empty (values clamped to [0, 1], NaN to 0). Positions outside the box are clamped to it, NaN
  // to the box's origin, and counted in last_clamped_count(). Fails with InvalidArgument for
  // wrong span sizes, with Internal if Draco fails.
  // `sequence`: the FRAME sequence this keyframe goes out with (meshopt updates name their
  // reference frames by it; the Draco formats ignore it).
  Status EncodeKeyframe(std::span<const glm::vec3> positions_m, std::span<const glm::vec3> normals,
                        std::span<const float> compression, std::vector<std::uint8_t>& out,
                        std::uint64_t sequence = 0);

  // Writes a delta frame: positions (and compression, when options().compression) in keyframe
  // order, in options().delta_format. Same inputs, clamping and errors as EncodeKeyframe; the
  // integer formats also fail (InvalidArgument) before the first keyframe.
  Status EncodeDelta(std::span<const glm::vec3> positions_m, std::span<const float> compression,
                     std::vector<std::uint8_t>& out);

  // A meshopt update (options().meshopt_updates; frame_codec.h, meshopt_update.h) of this
  // frame, going out with FRAME sequence `sequence`: the change against the last keyframe or
  // meshopt update encoded, whichever came last (chained: for a viewer that decoded that one).
  // Same inputs, clamping and errors as EncodeDelta; InvalidArgument without meshopt_updates
  // or before the first keyframe.
  Status EncodeMeshoptUpdate(std::span<const glm::vec3> positions_m,
                             std::span<const float> compression, std::vector<std::uint8_t>& out,
                             std::uint64_t sequence);
  // The frame of the last EncodeMeshoptUpdate as the change against the last keyframe, for a
  // viewer that skipped a frame since: written later, on any thread, only if someone needs it
  // (immutable snapshots; no copy of the frame is made). Empty (Write fails) when the last
  // encode was a keyframe or there was none.
  class MeshoptFromKeyframe {
   public:
    Status Write(std::vector<std::uint8_t>& out) const;
    std::uint64_t reference_sequence() const { return keyframe_sequence_; }

   private:
    friend class FrameEncoder;
    std::shared_ptr<const std::vector<std::int32_t>> current_, keyframe_;
    std::shared_ptr<const std::vector<std::uint32_t>> order_;
    int components_ = 0, value_bytes_ = 2;
    std::uint64_t keyframe_sequence_ = 0;
  };
  MeshoptFromKeyframe LastMeshoptFromKeyframe() const;
  // The sequence the last meshopt update was against (its chained reference).
  std::uint64_t last_meshopt_reference() const { return meshopt_reference_; }

  // Positions clamped into the box by the last encode (0 when the box covers the frame).
  std::size_t last_clamped_count() const { return last_clamped_count_; }

 private:
  struct Draco;  // Draco's mesh, point cloud, encoders and buffer (frame_encoder.cpp)
  FrameEncoder();

  FrameCodecOptions options_;
  std::size_t source_vertex_count_ = 0;
  std::size_t triangle_count_ = 0;
  std::vector<std::uint32_t> decoded_to_source_;
  std::size_t last_clamped_count_ = 0;
  std::unique_ptr<Draco> draco_;
  // Integer delta formats: q per decoded vertex and component (3, or 4 with compression).
  int delta_components_ = 0;
  bool has_keyframe_ = false;
  std::vector<std::int32_t> keyframe_q_, previous_q_, current_q_;
  // Meshopt updates: the fetch order (meshopt_update.h), value width, the keyframe's q and the
  // last frame's (shared with the MeshoptFromKeyframe snapshots, so never written once handed
  // out), the sequences they went with, scratch.
  std::shared_ptr<const std::vector<std::uint32_t>> fetch_order_;
  int meshopt_value_bytes_ = 2;
  std::shared_ptr<const std::vector<std::int32_t>> meshopt_keyframe_q_, meshopt_previous_q_;
  std::shared_ptr<std::vector<std::int32_t>> meshopt_current_q_;
  std::uint64_t keyframe_sequence_ = 0, meshopt_previous_sequence_ = 0, meshopt_reference_ = 0;
  bool meshopt_last_was_update_ = false;
  std::vector<std::uint8_t> meshopt_scratch_;

  std::size_t Quantize(std::span<const glm::vec3> positions_m, std::span<const float> compression,
                       std::vector<std::int32_t>& q) const;
};

}  // namespace handcast
