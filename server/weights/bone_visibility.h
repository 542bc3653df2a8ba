// Which bone is nearest to each surface vertex, among those the vertex can "see" (Baran &
// Popović 2007, §4: the segment from the vertex to the closest point of the bone must not leave
// the volume). Visibility is tested by ray casts against the surface with Embree, which is used
// here and nowhere else.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <glm/vec3.hpp>
#include <span>
#include <vector>

#include "core/status.h"
#include "mesh/triangle_mesh.h"

namespace handcast {

// A bone segment in the mesh's space (metres). Its heat goes to `joint` (the parent end); a
// joint with several children owns several segments.
struct BoneSegment {
  glm::vec3 from_m;
  glm::vec3 to_m;
  int joint = 0;
};

struct BoneVisibilityOptions {
  bool visibility = true;  // false: every bone counts as visible (no ray casts)
  // Ray origins sit this far inside the surface (along −normal), as a fraction of the mesh's
  // bounding-box diagonal, so a ray does not hit the triangles around its own vertex.
  double inset_fraction = 1e-4;
  // Bones whose distance is within this relative margin of the nearest share the vertex.
  double tie_tolerance = 1e-4;
};

// Per vertex, the joints owning the nearest visible bone segment (several on a tie), compressed:
// vertex i's joints are joints[joint_begin[i] .. joint_begin[i + 1]), all distinct.
struct NearestBones {
  std::vector<std::uint32_t> joint_begin;  // vertex_count + 1
  std::vector<int> joints;
  // Distance to the nearest visible bone, infinity where none is visible.
  std::vector<double> distance_m;
  std::size_t rays_cast = 0;
  std::size_t vertices_seeing_no_bone = 0;

  std::size_t vertex_count() const { return distance_m.size(); }
  std::span<const int> JointsOf(std::size_t vertex) const {
    return {joints.data() + joint_begin[vertex], joint_begin[vertex + 1] - joint_begin[vertex]};
  }
};

// Distance from `p` to the segment [a, b] and the closest point on it.
double DistanceToSegment(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b,
                         glm::dvec3* closest = nullptr);

// `mesh`: the welded surface (triangles counter-clockwise seen from outside; an inside-out
// mesh is detected by its signed volume and handled). Segments are tried nearest first, so a
// vertex costs one ray when its nearest bone is visible. Fails only when Embree does.
// `progress` (optional) is called with the fraction of vertices done.
StatusOr<NearestBones> FindNearestVisibleBones(const TriangleMesh& mesh,
                                               std::span<const BoneSegment> segments,
                                               const BoneVisibilityOptions& options,
                                               const std::function<void(double)>& progress = {});

}  // namespace handcast
