// Area-weighted vertex normals as a gather: prepared once per topology, then two streaming passes
// per frame that each write every value once (no scatter, no clearing pass).
//
//   1. face[t] = (p[b] − p[a]) × (p[c] − p[a]) for every triangle t = (a, b, c): twice the
//      triangle's area along its normal, so summing them weights each face by its area;
//   2. n[v] = normalise(Σ face[t] over the triangles t incident to v), the triangles of each
//      vertex listed in a CSR (offsets, triangle ids) in ascending triangle order.
//
// The sum per vertex runs over the same triangles in the same order as the scatter formula
// (start at zero, add each triangle's cross product in index order), so the result is the same
// float for float; tests/unit/deform/vertex_normals_test.cpp checks it against that formula on
// the WebXR hand at level 2. A vertex on no triangle, or whose triangles sum to zero (only
// degenerate ones), gets (0, 0, 0).
#pragma once

#include <cstddef>
#include <cstdint>
#include <glm/vec3.hpp>
#include <glm/vec4.hpp>
#include <span>
#include <vector>

#include "core/status.h"

namespace handcast {

class VertexNormalPlan {
 public:
  // Fails (InvalidArgument, naming the triangle) for an index count that is not a multiple of
  // 3, an index ≥ vertex_count, or more than 2^32 − 1 corners.
  static StatusOr<VertexNormalPlan> Create(std::size_t vertex_count,
                                           std::span<const std::uint32_t> indices);

  std::size_t vertex_count() const { return offsets_.size() - 1; }
  std::size_t triangle_count() const { return indices_.size() / 3; }
  std::size_t face_scratch_size() const { return triangle_count() + 1; }

  // positions and normals: vertex_count(); face_scratch: face_scratch_size() (the per-frame face
  // normals, 4 floats each, and a zero; overwritten). Allocates nothing. On x86-64, SSE2: each
  // lane does the scalar formula's operations in its order, so the floats are the same.
  void Compute(std::span<const glm::vec3> positions, std::span<glm::vec4> face_scratch,
               std::span<glm::vec3> normals) const;

  // The part of the surface whose normals depend on some `moved` vertices: the triangles on any
  // of them and the vertices of those triangles (both ascending, unique). Fails for a vertex
  // ≥ vertex_count().
  struct Region {
    std::vector<std::uint32_t> triangles, vertices;
  };
  StatusOr<Region> RegionOf(std::span<const std::uint32_t> moved) const;

  // After Compute() (same face_scratch and normals) and a change of the region's moved vertices
  // only: its faces and normals again, the rest kept. The floats are those a whole Compute() of
  // the new positions gives. Allocates nothing.
  void Recompute(const Region& region, std::span<const glm::vec3> positions,
                 std::span<glm::vec4> face_scratch, std::span<glm::vec3> normals) const;

 private:
  VertexNormalPlan() = default;
  // The same sums without SSE (other architectures, and meshes of fewer than 2 vertices).
  void ComputeScalar(std::span<const glm::vec3> positions, std::span<glm::vec4> face_scratch,
                     std::span<glm::vec3> normals) const;
  std::vector<std::uint32_t> indices_;                // the triangles, 3 per triangle
  std::vector<std::uint32_t> load_indices_;           // the same, the last vertex read as vertex 0
  std::vector<std::uint32_t> last_vertex_triangles_;  // the triangles on the last vertex
  std::vector<std::uint32_t> offsets_;  // vertex v: incident_[offsets_[v], offsets_[v+1])
  std::vector<std::uint32_t> incident_triangles_;  // ascending per vertex
  // The same lists for the per-frame pass: `width_` slots per vertex (the most common count,
  // padded with the zero face, index triangle_count()), the rest of a longer list in overflow
  // (vertices ascending, then a sentinel; offsets into overflow_triangles_).
  std::size_t width_ = 0;
  std::vector<std::uint32_t> slots_;
  std::vector<std::uint32_t> overflow_vertices_, overflow_offsets_, overflow_triangles_;
};

}  // namespace handcast
