#include "codec/meshopt_update.h"

#include <meshoptimizer.h>

#include <cstring>
#include <string>

namespace handcast {
namespace {

constexpr std::uint8_t kMagic[4] = {'H', 'C', 'M', 'O'};

void PutU32(std::uint8_t* p, std::uint32_t v) {
  for (int b = 0; b < 4; ++b) p[b] = static_cast<std::uint8_t>(v >> (8 * b));
}
void PutU64(std::uint8_t* p, std::uint64_t v) {
  for (int b = 0; b < 8; ++b) p[b] = static_cast<std::uint8_t>(v >> (8 * b));
}
std::uint64_t GetLe(const std::uint8_t* p, int bytes) {
  std::uint64_t v = 0;
  for (int b = 0; b < bytes; ++b) v |= static_cast<std::uint64_t>(p[b]) << (8 * b);
  return v;
}

}  // namespace

bool IsMeshoptUpdate(std::span<const std::uint8_t> bytes) {
  return bytes.size() >= 4 && std::memcmp(bytes.data(), kMagic, 4) == 0;
}

StatusOr<MeshoptUpdateHeader> ReadMeshoptUpdateHeader(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < kMeshoptHeaderBytes)
    return ParseError("meshopt update: " + std::to_string(bytes.size()) +
                      " bytes, the header needs " + std::to_string(kMeshoptHeaderBytes));
  if (!IsMeshoptUpdate(bytes)) return ParseError("meshopt update: magic is not \"HCMO\"");
  MeshoptUpdateHeader h;
  h.components = bytes[4];
  h.value_bytes = bytes[5];
  h.vertex_count = static_cast<std::uint32_t>(GetLe(bytes.data() + 6, 4));
  h.reference_sequence = GetLe(bytes.data() + 10, 8);
  if (h.components != 3 && h.components != 4)
    return ParseError("meshopt update: components " + std::to_string(h.components) +
                      ", expected 3 or 4");
  if (h.value_bytes != 2 && h.value_bytes != 4)
    return ParseError("meshopt update: value_bytes " + std::to_string(h.value_bytes) +
                      ", expected 2 or 4");
  if (h.vertex_count == 0) return ParseError("meshopt update: vertex_count 0");
  return h;
}

std::vector<std::uint32_t> MeshoptFetchOrder(std::span<const std::uint32_t> indices,
                                             std::size_t vertex_count) {
  std::vector<std::uint32_t> remap(vertex_count);
  const std::size_t used =
      meshopt_optimizeVertexFetchRemap(remap.data(), indices.data(), indices.size(), vertex_count);
  std::vector<std::uint32_t> order(vertex_count);
  std::size_t next = used;
  for (std::size_t v = 0; v < vertex_count; ++v) {
    const std::uint32_t r = remap[v];
    if (r == ~0u)
      order[next++] = static_cast<std::uint32_t>(v);
    else
      order[r] = static_cast<std::uint32_t>(v);
  }
  return order;
}

int MeshoptValueBytes(int position_bits, int compression_bits) {
  return position_bits <= 15 && compression_bits <= 15 ? 2 : 4;
}

Status WriteMeshoptUpdate(std::span<const std::int32_t> current,
                          std::span<const std::int32_t> reference, int components, int value_bytes,
                          std::span<const std::uint32_t> fetch_order,
                          std::uint64_t reference_sequence, std::vector<std::uint8_t>& scratch,
                          std::vector<std::uint8_t>& out) {
  const std::size_t n = fetch_order.size();
  const auto c = static_cast<std::size_t>(components);
  if ((components != 3 && components != 4) || (value_bytes != 2 && value_bytes != 4) || n == 0 ||
      current.size() != n * c || reference.size() != n * c || n > 0xffffffffu)
    return InvalidArgument("meshopt update: inconsistent sizes");
  const std::size_t stride = 4 * static_cast<std::size_t>(value_bytes);
  scratch.resize(n * stride);
  std::uint8_t* v = scratch.data();
  if (value_bytes == 2) {
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t s = fetch_order[i] * c;
      std::int16_t d[4] = {0, 0, 0, 0};
      for (std::size_t k = 0; k < c; ++k)
        d[k] = static_cast<std::int16_t>(current[s + k] - reference[s + k]);
      std::memcpy(v + i * 8, d, 8);  // little-endian host (x86-64, arm64)
    }
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t s = fetch_order[i] * c;
      std::uint32_t d[4] = {0, 0, 0, 0};
      for (std::size_t k = 0; k < c; ++k)
        d[k] = static_cast<std::uint32_t>(current[s + k]) -
               static_cast<std::uint32_t>(reference[s + k]);
      std::memcpy(v + i * 16, d, 16);
    }
  }
  out.resize(kMeshoptHeaderBytes + meshopt_encodeVertexBufferBound(n, stride));
  std::memcpy(out.data(), kMagic, 4);
  out[4] = static_cast<std::uint8_t>(components);
  out[5] = static_cast<std::uint8_t>(value_bytes);
  PutU32(out.data() + 6, static_cast<std::uint32_t>(n));
  PutU64(out.data() + 10, reference_sequence);
  const std::size_t written = meshopt_encodeVertexBuffer(
      out.data() + kMeshoptHeaderBytes, out.size() - kMeshoptHeaderBytes, v, n, stride);
  if (written == 0) return Internal("meshopt update: meshopt_encodeVertexBuffer failed");
  out.resize(kMeshoptHeaderBytes + written);
  return Status::Ok();
}

Status ApplyMeshoptUpdate(std::span<const std::uint8_t> bytes, const MeshoptUpdateHeader& header,
                          std::span<const std::int32_t> reference, int components,
                          std::span<const std::uint32_t> fetch_order,
                          std::vector<std::uint8_t>& scratch, std::vector<std::int32_t>& next) {
  const std::size_t n = fetch_order.size();
  const auto c = static_cast<std::size_t>(components);
  if (header.vertex_count != n)
    return ParseError("meshopt update: " + std::to_string(header.vertex_count) +
                      " vertices, expected " + std::to_string(n) +
                      " (the keyframe's vertex count)");
  if (header.components != components)
    return ParseError("meshopt update: " + std::to_string(header.components) +
                      " components, expected " + std::to_string(components));
  if (reference.size() != n * c) return ParseError("meshopt update: no reference of that size");
  if (bytes.size() < kMeshoptHeaderBytes) return ParseError("meshopt update: short payload");
  const std::size_t stride = 4 * static_cast<std::size_t>(header.value_bytes);
  scratch.resize(n * stride);
  if (meshopt_decodeVertexBuffer(scratch.data(), n, stride, bytes.data() + kMeshoptHeaderBytes,
                                 bytes.size() - kMeshoptHeaderBytes) != 0)
    return ParseError("meshopt update: the vertex codec refused the bytes");
  next.resize(n * c);
  const std::uint8_t* v = scratch.data();
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t s = static_cast<std::size_t>(fetch_order[i]) * c;
    if (s + c > next.size()) return ParseError("meshopt update: bad fetch order");
    for (std::size_t k = 0; k < c; ++k) {
      std::uint32_t d;
      if (header.value_bytes == 2) {
        std::int16_t d16;
        std::memcpy(&d16, v + i * 8 + 2 * k, 2);
        d = static_cast<std::uint32_t>(static_cast<std::int32_t>(d16));
      } else {
        std::memcpy(&d, v + i * 16 + 4 * k, 4);
      }
      next[s + k] = static_cast<std::int32_t>(static_cast<std::uint32_t>(reference[s + k]) + d);
    }
  }
  return Status::Ok();
}

}  // namespace handcast
