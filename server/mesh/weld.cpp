#include "mesh/weld.h"

#include <cmath>
#include <glm/geometric.hpp>
#include <unordered_map>

namespace handcast {
namespace {

struct CellHash {
  std::size_t operator()(const glm::i64vec3& c) const {
    return static_cast<std::size_t>(c.x * 73856093ll ^ c.y * 19349663ll ^ c.z * 83492791ll);
  }
};

}  // namespace

WeldedMesh WeldByPosition(const TriangleMesh& mesh, float tolerance_m) {
  WeldedMesh out;
  const std::size_t n = mesh.vertex_count();
  out.welded_from_vertex.resize(n);
  // Cells of size 2*tolerance; a vertex checks its own and the 26 neighbouring cells, so every
  // pair closer than the tolerance is found.
  const double cell = std::max(2.0 * static_cast<double>(tolerance_m), 1e-12);
  std::unordered_multimap<glm::i64vec3, std::uint32_t, CellHash> grid;
  grid.reserve(n);
  const float tol2 = tolerance_m * tolerance_m;
  for (std::size_t v = 0; v < n; ++v) {
    const glm::vec3 p = mesh.positions_m[v];
    const glm::i64vec3 c(static_cast<std::int64_t>(std::floor(p.x / cell)),
                         static_cast<std::int64_t>(std::floor(p.y / cell)),
                         static_cast<std::int64_t>(std::floor(p.z / cell)));
    std::int64_t found = -1;
    for (int dz = -1; dz <= 1 && found < 0; ++dz)
      for (int dy = -1; dy <= 1 && found < 0; ++dy)
        for (int dx = -1; dx <= 1 && found < 0; ++dx) {
          auto range = grid.equal_range(c + glm::i64vec3(dx, dy, dz));
          for (auto it = range.first; it != range.second; ++it) {
            const glm::vec3 d = out.mesh.positions_m[it->second] - p;
            if (glm::dot(d, d) <= tol2) {
              found = it->second;
              break;
            }
          }
        }
    if (found < 0) {
      found = static_cast<std::int64_t>(out.mesh.positions_m.size());
      out.mesh.positions_m.push_back(p);
      out.vertex_from_welded.push_back(static_cast<std::uint32_t>(v));
      grid.emplace(c, static_cast<std::uint32_t>(found));
    }
    out.welded_from_vertex[v] = static_cast<std::uint32_t>(found);
  }
  out.mesh.indices.reserve(mesh.indices.size());
  for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const std::uint32_t a = out.welded_from_vertex[mesh.indices[t]];
    const std::uint32_t b = out.welded_from_vertex[mesh.indices[t + 1]];
    const std::uint32_t c = out.welded_from_vertex[mesh.indices[t + 2]];
    if (a == b || b == c || a == c) continue;
    out.mesh.indices.insert(out.mesh.indices.end(), {a, b, c});
  }
  return out;
}

}  // namespace handcast
