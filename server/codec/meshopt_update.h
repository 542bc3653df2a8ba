// The meshopt update payload (FrameCodecOptions::meshopt_updates; PROTOCOL.md section 5,
// FRAME, "meshopt updates"): the integer change of every vertex's quantised values against a
// reference frame the viewer holds, coded with meshoptimizer's vertex codec. meshoptimizer is
// used here and nowhere else.
//
// Layout (little-endian), 18 bytes of header and then meshoptimizer's bytes:
//
//   0   4 bytes  magic "HCMO" (a Draco payload starts "DRACO": the two never mix)
//   4   u8       components C: 3 (qx, qy, qz) or 4 (and qc, the stretch scalar)
//   5   u8       value_bytes B: 2 (int16 changes; every bits setting ≤ 15) or 4 (int32)
//   6   u32      vertex_count N: the keyframe's vertex count
//   10  u64      reference_sequence: the FRAME sequence of the frame the change is against —
//                the last keyframe's or the frame just before this one; a viewer applies it
//                only when it holds exactly that frame
//   18  bytes    meshopt_encodeVertexBuffer (codec version 0, as libmeshoptimizer 0.18 writes
//                it; the npm `meshoptimizer` decoder reads it) of N vertices of 4·B bytes each:
//                the C changes Δq (two's complement, the 4th 0 when C = 3), vertex i of the
//                buffer being keyframe vertex fetch_order[i] (MeshoptFetchOrder below).
//
// A client holds q per vertex (frame_codec.h): q_new = q_reference + Δq (wrapping int32).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "core/status.h"

namespace handcast {

inline constexpr std::size_t kMeshoptHeaderBytes = 18;

struct MeshoptUpdateHeader {
  int components = 3;   // 3 or 4
  int value_bytes = 2;  // 2 or 4
  std::uint32_t vertex_count = 0;
  std::uint64_t reference_sequence = 0;
};

// True when `bytes` starts with the magic (it may still be malformed).
bool IsMeshoptUpdate(std::span<const std::uint8_t> bytes);

// ParseError naming the field for a short payload, a wrong magic, C ∉ {3, 4}, B ∉ {2, 4} or
// N = 0.
StatusOr<MeshoptUpdateHeader> ReadMeshoptUpdateHeader(std::span<const std::uint8_t> bytes);

// The fetch order both ends compute from the keyframe's triangles (in keyframe order): the
// vertices in the order the triangle list first names them, then any vertex no triangle names,
// in keyframe order (meshopt_optimizeVertexFetchRemap, completed). Neighbours on the surface
// come out next to each other, so meshoptimizer's vertex-to-vertex prediction works. Indices
// must be < vertex_count (the decoders check keyframes before).
std::vector<std::uint32_t> MeshoptFetchOrder(std::span<const std::uint32_t> indices,
                                             std::size_t vertex_count);

// The value width for a stream's grid: 2 bytes when every change fits int16 (position_bits and
// compression_bits ≤ 15), else 4.
int MeshoptValueBytes(int position_bits, int compression_bits);

// Writes header + the change current − reference (both q arrays of N·C values in keyframe
// order) into `out` (resized; capacity kept). `scratch` holds the interleaved vertices.
// InvalidArgument for inconsistent sizes.
Status WriteMeshoptUpdate(std::span<const std::int32_t> current,
                          std::span<const std::int32_t> reference, int components, int value_bytes,
                          std::span<const std::uint32_t> fetch_order,
                          std::uint64_t reference_sequence, std::vector<std::uint8_t>& scratch,
                          std::vector<std::uint8_t>& out);

// Decodes the payload over `reference` (N·C q values in keyframe order) into `next` (resized).
// ParseError for a header that does not match (C, N) or bytes meshoptimizer refuses; `next` is
// then unspecified (callers decode into scratch). Never reads or writes out of bounds.
Status ApplyMeshoptUpdate(std::span<const std::uint8_t> bytes, const MeshoptUpdateHeader& header,
                          std::span<const std::int32_t> reference, int components,
                          std::span<const std::uint32_t> fetch_order,
                          std::vector<std::uint8_t>& scratch, std::vector<std::int32_t>& next);

}  // namespace handcast
