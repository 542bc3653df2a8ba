// A kd-tree over a fixed point set, for the one-time wrinkle binding (nearest rest vertex of a
// curve sample, vertices within a curve's width). The one seam to FLANN (docs/algorithms.md,
// sections "Radiating curves with a kd-tree" and "Pitfalls and costs"): FLANN's headers are
// included by kd_tree.cpp only, because they #define BLOCK_BYTES, which breaks Boost.Beast in any
// translation unit that sees both. Swapping FLANN for nanoflann touches kd_tree.cpp alone.
//
// Exact search (FLANN KDTreeSingleIndex, L2). Distances here are plain metres; the squaring
// FLANN's radiusSearch wants happens inside. The tree keeps its own copy of the points (a
// flann::Matrix does not own memory). Searches are const and may run concurrently.
#pragma once

#include <cstdint>
#include <glm/vec3.hpp>
#include <memory>
#include <span>
#include <vector>

#include "core/status.h"

namespace handcast {

class KdTree {
 public:
  struct Neighbor {
    std::uint32_t index = 0;  // into the points given to Build()
    float distance_m = 0.0f;
  };

  // Copies `points_m` (at least one point, all finite, fewer than 2^32).
  static StatusOr<KdTree> Build(std::span<const glm::vec3> points_m);

  KdTree();
  KdTree(KdTree&&) noexcept;
  KdTree& operator=(KdTree&&) noexcept;
  ~KdTree();

  std::size_t size() const;
  // The nearest point to `query` (ties: any). Requires size() > 0.
  Neighbor Nearest(const glm::vec3& query) const;
  // Every point with distance ≤ radius_m, nearest first; replaces the contents of `out`.
  void WithinRadius(const glm::vec3& query, float radius_m, std::vector<Neighbor>* out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace handcast
