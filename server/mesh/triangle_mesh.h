// The surface every stage works on: positions in metres, unit normals, triangles as index
// triples. Positions and normals are contiguous glm::vec3 (12 bytes, no padding), so a span of
// them is also a span of 3 * vertex_count floats.
#pragma once

#include <cstddef>
#include <cstdint>
#include <glm/vec3.hpp>
#include <span>
#include <vector>

namespace handcast {

static_assert(sizeof(glm::vec3) == 3 * sizeof(float), "vec3 must be tightly packed");

struct TriangleMesh {
  std::vector<glm::vec3> positions_m;
  std::vector<glm::vec3> normals;      // same length as positions_m, or empty
  std::vector<std::uint32_t> indices;  // 3 per triangle, counter-clockwise seen from outside

  std::size_t vertex_count() const { return positions_m.size(); }
  std::size_t triangle_count() const { return indices.size() / 3; }
};

// Area-weighted vertex normals of `indices` over `positions`, written to `normals` (same length
// as positions; every index < positions.size()); vertices on no triangle get (0, 0, 0). For
// one-off use (loading, preparation): it prepares a VertexNormalPlan each call and allocates.
// Per frame, keep a VertexNormalPlan (mesh/vertex_normal_plan.h), which allocates nothing.
void ComputeVertexNormals(std::span<const glm::vec3> positions,
                          std::span<const std::uint32_t> indices, std::span<glm::vec3> normals);

}  // namespace handcast
