#include "mesh/mesh_io.h"

#include <cstdio>
#include <cstring>
#include <string>

#include "core/file_io.h"

namespace handcast {
namespace {

bool EndsWith(const std::string& s, const char* suffix) {
  const std::size_t n = std::strlen(suffix);
  if (s.size() < n) return false;
  for (std::size_t i = 0; i < n; ++i) {
    char c = s[s.size() - n + i];
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
    if (c != suffix[i]) return false;
  }
  return true;
}

void AppendF(std::string& out, const char* fmt, double a, double b, double c) {
  char buf[128];
  const int n = std::snprintf(buf, sizeof buf, fmt, a, b, c);
  out.append(buf, static_cast<std::size_t>(n));
}

std::string EncodeObj(std::span<const glm::vec3> p, std::span<const glm::vec3> n,
                      std::span<const std::uint32_t> idx) {
  std::string out = "# handcast mesh: metres\n";
  out.reserve(p.size() * 80 + idx.size() * 12);
  for (const glm::vec3& v : p) AppendF(out, "v %.9g %.9g %.9g\n", v.x, v.y, v.z);
  for (const glm::vec3& v : n) AppendF(out, "vn %.7g %.7g %.7g\n", v.x, v.y, v.z);
  for (std::size_t t = 0; t + 2 < idx.size(); t += 3) {
    char buf[96];
    const unsigned a = idx[t] + 1, b = idx[t + 1] + 1, c = idx[t + 2] + 1;
    const int len =
        n.empty() ? std::snprintf(buf, sizeof buf, "f %u %u %u\n", a, b, c)
                  : std::snprintf(buf, sizeof buf, "f %u//%u %u//%u %u//%u\n", a, a, b, b, c, c);
    out.append(buf, static_cast<std::size_t>(len));
  }
  return out;
}

template <typename T>
void AppendRaw(std::string& out, const T& v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof v);
}

std::string EncodePly(std::span<const glm::vec3> p, std::span<const glm::vec3> n,
                      std::span<const std::uint32_t> idx, std::span<const float> scalar) {
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment handcast mesh: metres\n";
  out += "element vertex " + std::to_string(p.size()) + "\n";
  out += "property float x\nproperty float y\nproperty float z\n";
  if (!n.empty()) out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (!scalar.empty()) out += "property float compression\n";
  out += "element face " + std::to_string(idx.size() / 3) + "\n";
  out += "property list uchar uint vertex_indices\nend_header\n";
  for (std::size_t i = 0; i < p.size(); ++i) {
    AppendRaw(out, p[i]);
    if (!n.empty()) AppendRaw(out, n[i]);
    if (!scalar.empty()) AppendRaw(out, scalar[i]);
  }
  for (std::size_t t = 0; t + 2 < idx.size(); t += 3) {
    AppendRaw(out, static_cast<std::uint8_t>(3));
    AppendRaw(out, idx[t]);
    AppendRaw(out, idx[t + 1]);
    AppendRaw(out, idx[t + 2]);
  }
  return out;
}

}  // namespace

Status WriteMesh(const std::string& path, std::span<const glm::vec3> positions,
                 std::span<const glm::vec3> normals, std::span<const std::uint32_t> indices,
                 std::span<const float> vertex_scalar) {
  if (!normals.empty() && normals.size() != positions.size())
    return InvalidArgument(path + ": normal count differs from vertex count");
  if (!vertex_scalar.empty() && vertex_scalar.size() != positions.size())
    return InvalidArgument(path + ": scalar count differs from vertex count");
  if (EndsWith(path, ".obj"))
    return WriteFileAtomically(path, EncodeObj(positions, normals, indices));
  if (EndsWith(path, ".ply"))
    return WriteFileAtomically(path, EncodePly(positions, normals, indices, vertex_scalar));
  return InvalidArgument(path + ": output must end in .obj or .ply");
}

}  // namespace handcast
