#include "weights/weight_cache.h"

#include <spdlog/spdlog.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <system_error>

#include "core/file_io.h"

namespace handcast {
namespace {

// File layout, all little-endian:
//   "HCWT" | version u32 | key u64 | vertex count u64 |
//   joints u16 × 4n | weights f32 × 4n | checksum u64 (FNV-1a of every byte before it)
constexpr char kMagic[4] = {'H', 'C', 'W', 'T'};
constexpr std::uint32_t kFormatVersion = 1;
constexpr std::size_t kHeaderBytes = 4 + 4 + 8 + 8;
constexpr std::size_t kBytesPerVertex = kMaxInfluences * (sizeof(std::uint16_t) + sizeof(float));
constexpr std::size_t kChecksumBytes = 8;
// Bumped whenever bone_heat.cpp, bone_visibility.cpp or cotangent_laplacian.cpp change what
// they compute, so stale caches stop matching.
constexpr std::uint32_t kAlgorithmVersion = 1;

constexpr std::uint64_t kFnvOffset = 0xcbf29ce484222325ull;
constexpr std::uint64_t kFnvPrime = 0x100000001b3ull;

// FNV-1a, 64 bit, fed integers byte by byte in little-endian order so the key and checksum do
// not depend on the host.
class Fnv1a {
 public:
  void Bytes(const void* data, std::size_t size) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < size; ++i) hash_ = (hash_ ^ p[i]) * kFnvPrime;
  }
  void U8(std::uint8_t v) { Bytes(&v, 1); }
  void U32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) U8(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void U64(std::uint64_t v) {
    for (int i = 0; i < 8; ++i) U8(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void F32(float v) { U32(std::bit_cast<std::uint32_t>(v)); }
  void F64(double v) { U64(std::bit_cast<std::uint64_t>(v)); }
  std::uint64_t value() const { return hash_; }

 private:
  std::uint64_t hash_ = kFnvOffset;
};

std::uint64_t Checksum(std::string_view bytes) {
  Fnv1a h;
  h.Bytes(bytes.data(), bytes.size());
  return h.value();
}

void PutU16(std::string& out, std::uint16_t v) {
  out.push_back(static_cast<char>(v & 0xff));
  out.push_back(static_cast<char>(v >> 8));
}
void PutU32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void PutU64(std::string& out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

// Readers for a position the caller has bounds-checked.
std::uint64_t GetLe(std::string_view bytes, std::size_t at, int size) {
  std::uint64_t v = 0;
  for (int i = 0; i < size; ++i)
    v |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes[at + i])) << (8 * i);
  return v;
}

std::string Hex(std::uint64_t v) {
  char buffer[17];
  std::snprintf(buffer, sizeof(buffer), "%016llx", static_cast<unsigned long long>(v));
  return buffer;
}

// Expected file size for `vertex_count` vertices, or 0 if it would overflow.
std::size_t FileBytes(std::size_t vertex_count) {
  constexpr std::size_t kMax = std::numeric_limits<std::size_t>::max();
  if (vertex_count > (kMax - kHeaderBytes - kChecksumBytes) / kBytesPerVertex) return 0;
  return kHeaderBytes + vertex_count * kBytesPerVertex + kChecksumBytes;
}

}  // namespace

std::uint64_t WeightCacheKey(const TriangleMesh& mesh, const Skeleton& skeleton,
                             const BoneHeatOptions& options) {
  Fnv1a h;
  h.Bytes(kMagic, sizeof(kMagic));
  h.U32(kFormatVersion);
  h.U32(kAlgorithmVersion);
  h.U64(mesh.vertex_count());
  for (const glm::vec3& p : mesh.positions_m) {
    h.F32(p.x);
    h.F32(p.y);
    h.F32(p.z);
  }
  h.U64(mesh.indices.size());
  for (std::uint32_t i : mesh.indices) h.U32(i);
  h.U64(skeleton.names.size());
  for (std::size_t j = 0; j < skeleton.names.size(); ++j) {
    h.U64(skeleton.names[j].size());
    h.Bytes(skeleton.names[j].data(), skeleton.names[j].size());
    h.U32(static_cast<std::uint32_t>(j < skeleton.parents.size() ? skeleton.parents[j] : -2));
    if (j < skeleton.bind_world.size())
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) h.F32(skeleton.bind_world[j][c][r]);
  }
  h.F64(options.heat_c);
  h.F32(options.min_weight);
  h.U8(options.visibility ? 1 : 0);
  return h.value();
}

std::string DefaultWeightCacheDir() {
  auto env = [](const char* name) -> std::string {
    const char* v = std::getenv(name);
    return v != nullptr ? std::string(v) : std::string();
  };
  if (std::string dir = env("HANDCAST_CACHE_DIR"); !dir.empty()) return dir;
  // The XDG base directory spec says to ignore a relative XDG_CACHE_HOME.
  if (std::string xdg = env("XDG_CACHE_HOME"); !xdg.empty() && xdg.front() == '/')
    return xdg + "/handcast";
  if (std::string home = env("HOME"); !home.empty()) return home + "/.cache/handcast";
  return "";
}

std::string EncodeWeightCache(const SkinWeights& weights, std::uint64_t key) {
  const std::size_t n = weights.vertex_count();
  std::string out;
  out.reserve(FileBytes(n));
  out.append(kMagic, sizeof(kMagic));
  PutU32(out, kFormatVersion);
  PutU64(out, key);
  PutU64(out, n);
  for (std::size_t i = 0; i < n * kMaxInfluences; ++i)
    PutU16(out, i < weights.joints.size() ? weights.joints[i] : 0);
  for (std::size_t i = 0; i < n * kMaxInfluences; ++i)
    PutU32(out, std::bit_cast<std::uint32_t>(weights.weights[i]));
  PutU64(out, Checksum(out));
  return out;
}

StatusOr<SkinWeights> DecodeWeightCache(std::string_view bytes, std::uint64_t key,
                                        std::size_t vertex_count, int joint_count) {
  if (joint_count <= 0 || joint_count > 65536)
    return InvalidArgument("weight cache: joint count " + std::to_string(joint_count) +
                           " out of range");
  if (bytes.size() < kHeaderBytes + kChecksumBytes)
    return ParseError("weight cache: " + std::to_string(bytes.size()) +
                      " bytes is shorter than the header");
  if (std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    return ParseError("weight cache: not a weight cache (bad magic)");
  const auto version = static_cast<std::uint32_t>(GetLe(bytes, 4, 4));
  if (version != kFormatVersion)
    return ParseError("weight cache: format version " + std::to_string(version) + ", expected " +
                      std::to_string(kFormatVersion));
  const std::uint64_t file_key = GetLe(bytes, 8, 8);
  if (file_key != key)
    return ParseError("weight cache: key " + Hex(file_key) + " is not the expected " + Hex(key));
  const std::uint64_t file_vertices = GetLe(bytes, 16, 8);
  if (file_vertices != vertex_count)
    return ParseError("weight cache: " + std::to_string(file_vertices) +
                      " vertices, the mesh has " + std::to_string(vertex_count));
  const std::size_t expected = FileBytes(vertex_count);
  if (expected == 0 || bytes.size() != expected)
    return ParseError("weight cache: " + std::to_string(bytes.size()) + " bytes, expected " +
                      std::to_string(expected));
  const std::size_t body = expected - kChecksumBytes;
  if (GetLe(bytes, body, 8) != Checksum(bytes.substr(0, body)))
    return ParseError("weight cache: checksum mismatch (the file is corrupt)");

  SkinWeights out;
  const std::size_t slots = vertex_count * kMaxInfluences;
  out.joints.resize(slots);
  out.weights.resize(slots);
  const std::size_t weights_at = kHeaderBytes + slots * sizeof(std::uint16_t);
  for (std::size_t i = 0; i < slots; ++i) {
    out.joints[i] = static_cast<std::uint16_t>(GetLe(bytes, kHeaderBytes + 2 * i, 2));
    out.weights[i] =
        std::bit_cast<float>(static_cast<std::uint32_t>(GetLe(bytes, weights_at + 4 * i, 4)));
  }
  // The checksum only proves the bytes are what some writer wrote; check what they mean too.
  for (std::size_t v = 0; v < vertex_count; ++v) {
    float sum = 0.0f;
    for (int k = 0; k < kMaxInfluences; ++k) {
      const std::size_t i = v * kMaxInfluences + static_cast<std::size_t>(k);
      const float w = out.weights[i];
      if (!std::isfinite(w) || w < 0.0f || w > 1.0f)
        return ParseError("weight cache: vertex " + std::to_string(v) + ": weight " +
                          std::to_string(w) + " is not in [0, 1]");
      if (out.joints[i] >= joint_count)
        return ParseError("weight cache: vertex " + std::to_string(v) + ": joint " +
                          std::to_string(out.joints[i]) + " out of range (skeleton has " +
                          std::to_string(joint_count) + ")");
      sum += w;
    }
    if (std::fabs(sum - 1.0f) > 1e-3f)
      return ParseError("weight cache: vertex " + std::to_string(v) + ": weights sum to " +
                        std::to_string(sum) + ", expected 1");
  }
  return out;
}

StatusOr<SkinWeights> LoadOrComputeBoneHeatWeights(const TriangleMesh& mesh,
                                                   const Skeleton& skeleton,
                                                   const BoneHeatOptions& options,
                                                   const std::string& cache_dir,
                                                   const ProgressFn& progress, bool* from_cache) {
  if (from_cache != nullptr) *from_cache = false;
  if (cache_dir.empty()) return ComputeBoneHeatWeights(mesh, skeleton, options, progress);

  const std::uint64_t key = WeightCacheKey(mesh, skeleton, options);
  const std::string path = cache_dir + "/weights-" + Hex(key) + ".bin";
  const std::size_t expected = FileBytes(mesh.vertex_count());
  StatusOr<std::string> bytes = ReadFileToString(path, expected);
  if (bytes.ok()) {
    StatusOr<SkinWeights> cached =
        DecodeWeightCache(*bytes, key, mesh.vertex_count(), skeleton.joint_count());
    if (cached.ok()) {
      spdlog::debug("heat weights: loaded from {}", path);
      if (from_cache != nullptr) *from_cache = true;
      return cached;
    }
    spdlog::warn("heat weights: ignoring cache file {}: {}; recomputing", path,
                 cached.status().message());
  } else if (bytes.status().code() != StatusCode::kNotFound) {
    spdlog::warn("heat weights: cannot read cache file: {}; recomputing", bytes.status().message());
  }

  HANDCAST_ASSIGN_OR_RETURN(SkinWeights weights,
                            ComputeBoneHeatWeights(mesh, skeleton, options, progress));
  // A cache that cannot be written costs the next start some time, nothing else.
  std::error_code ec;
  std::filesystem::create_directories(cache_dir, ec);
  if (ec) {
    spdlog::warn("heat weights: cannot create cache folder {}: {}", cache_dir, ec.message());
    return weights;
  }
  const Status written = WriteFileAtomically(path, EncodeWeightCache(weights, key));
  if (!written.ok()) {
    spdlog::warn("heat weights: cannot write cache: {}", written.message());
    std::filesystem::remove(path + ".tmp", ec);
  } else {
    spdlog::debug("heat weights: cached in {}", path);
  }
  return weights;
}

}  // namespace handcast
