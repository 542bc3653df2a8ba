// Loop subdivision (Loop 1987) of a triangle mesh through OpenSubdiv's Far stencil tables.
// OpenSubdiv is used here and nowhere else: nothing of it shows in this header.
//
// Prepare once per (topology, level) with Create(); every frame Refine() applies the stencils
// of the last level to the deformed coarse positions (each fine vertex is a fixed weighted sum
// of coarse vertices, weights summing to 1), allocating nothing.
//
// The coarse mesh must be welded (WeldByPosition): a glTF seam is a boundary to Loop, and the
// refined surface would tear open along it. Boundaries that are real (an open patch) follow the
// crease rule along the boundary edges (OpenSubdiv VTX_BOUNDARY_EDGE_ONLY).
#pragma once

#include <cstddef>
#include <cstdint>
#include <glm/vec3.hpp>
#include <memory>
#include <span>
#include <vector>

#include "core/status.h"
#include "mesh/triangle_mesh.h"

namespace handcast {

// Immutable once made; movable, not copyable (a moved-from one may only be assigned or
// destroyed). Refine() and RefineAttribute() are const and may run from several threads at once
// on different outputs.
class LoopSubdivider {
 public:
  static constexpr int kMaxLevel = 4;

  // `coarse`: a welded triangle mesh; only its indices and vertex count are read. `level` in
  // [0, kMaxLevel]; level 0 is the identity (Refine copies, fine_indices == coarse indices).
  // Fails with InvalidArgument, naming the triangle or edge, for a bad level, an index count not
  // a multiple of 3, an index out of range, a triangle that uses a vertex twice, an edge on more
  // than two triangles (non-manifold) or two triangles winding an edge the same way
  // (inconsistent orientation), or topology OpenSubdiv refuses. Open boundaries and vertices on
  // no triangle are accepted (the latter are carried through unchanged). Level 0 checks only the
  // indices: it passes any triangle list through.
  static StatusOr<LoopSubdivider> Create(const TriangleMesh& coarse, int level);

  LoopSubdivider(LoopSubdivider&&) noexcept;
  LoopSubdivider& operator=(LoopSubdivider&&) noexcept;
  LoopSubdivider(const LoopSubdivider&) = delete;
  LoopSubdivider& operator=(const LoopSubdivider&) = delete;
  ~LoopSubdivider();

  int level() const { return level_; }
  std::size_t coarse_vertex_count() const { return coarse_vertex_count_; }
  std::size_t fine_vertex_count() const { return fine_vertex_count_; }
  std::size_t fine_triangle_count() const { return fine_indices_.size() / 3; }
  // Total (vertex, weight) terms over all stencils: the work and the table size (8 bytes each)
  // of one Refine(). 0 at level 0.
  std::size_t stencil_weight_count() const;
  // 3 per fine triangle, wound like the coarse triangle each one came from. Fine vertices
  // [0, coarse_vertex_count()) descend from the coarse vertices of the same index (OpenSubdiv
  // orders vertex children first); the rest are born on edges.
  std::span<const std::uint32_t> fine_indices() const { return fine_indices_; }

  // fine[i] = sum of stencil weights * coarse positions. Sizes must be exactly
  // coarse_vertex_count() and fine_vertex_count() (asserted); `fine` must not alias `coarse`.
  // Allocates nothing.
  void Refine(std::span<const glm::vec3> coarse, std::span<glm::vec3> fine) const;

  // The same stencils over any per-vertex float attribute with `stride` floats per vertex
  // (stride >= 1): coarse.size() == stride * coarse_vertex_count(), fine.size() ==
  // stride * fine_vertex_count() (asserted). Allocates nothing.
  void RefineAttribute(std::span<const float> coarse, std::span<float> fine, int stride) const;

 private:
  struct Stencils;  // wraps the OpenSubdiv stencil table

  LoopSubdivider() = default;

  int level_ = 0;
  std::size_t coarse_vertex_count_ = 0;
  std::size_t fine_vertex_count_ = 0;
  std::vector<std::uint32_t> fine_indices_;
  std::unique_ptr<const Stencils> stencils_;  // null at level 0
};

}  // namespace handcast
