// Small synthetic rigs for tests: a closed cylinder along -Z with a two-bone chain and a
// smooth weight ramp across the joint, the classic setting for candy-wrapper and
// elbow-collapse checks.
#pragma once

#include <cmath>
#include <glm/geometric.hpp>
#include <numbers>
#include <vector>

#include "rig/rig.h"

namespace handcast::testing {

struct CylinderRig {
  Rig rig;
  SkinWeights weights;
  int rings = 0, segments = 0;
  float joint_z = 0.0f;
  // Index of vertex (ring r, segment s); ring 0 at z = 0, the last at z = -length.
  std::uint32_t Vertex(int r, int s) const {
    return static_cast<std::uint32_t>(r * segments + ((s % segments) + segments) % segments);
  }
};

// Joints: "upper" at z=0 and "lower" at z=-length/2 (the joint), "end" at z=-length; rings
// inside blend_width_m of the joint ramp linearly from upper to lower.
inline CylinderRig MakeCylinderRig(float radius_m = 0.01f, float length_m = 0.1f, int rings = 41,
                                   int segments = 32, float blend_width_m = 0.02f) {
  CylinderRig c;
  c.rings = rings;
  c.segments = segments;
  c.joint_z = -length_m / 2;
  TriangleMesh& m = c.rig.mesh;
  for (int r = 0; r < rings; ++r) {
    const float z = -length_m * static_cast<float>(r) / static_cast<float>(rings - 1);
    for (int s = 0; s < segments; ++s) {
      const float phi =
          2.0f * std::numbers::pi_v<float> * static_cast<float>(s) / static_cast<float>(segments);
      m.positions_m.emplace_back(radius_m * std::cos(phi), radius_m * std::sin(phi), z);
      m.normals.emplace_back(std::cos(phi), std::sin(phi), 0.0f);
    }
  }
  for (int r = 0; r + 1 < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const auto a = c.Vertex(r, s), b = c.Vertex(r, s + 1), cc = c.Vertex(r + 1, s),
                 d = c.Vertex(r + 1, s + 1);
      m.indices.insert(m.indices.end(), {a, cc, b, b, cc, d});
    }
  // Caps: centre vertices.
  const auto top = static_cast<std::uint32_t>(m.positions_m.size());
  m.positions_m.emplace_back(0.0f, 0.0f, 0.0f);
  m.normals.emplace_back(0.0f, 0.0f, 1.0f);
  const auto bottom = static_cast<std::uint32_t>(m.positions_m.size());
  m.positions_m.emplace_back(0.0f, 0.0f, -length_m);
  m.normals.emplace_back(0.0f, 0.0f, -1.0f);
  for (int s = 0; s < segments; ++s) {
    m.indices.insert(m.indices.end(), {top, c.Vertex(0, s), c.Vertex(0, s + 1)});
    m.indices.insert(m.indices.end(), {c.Vertex(rings - 1, s), bottom, c.Vertex(rings - 1, s + 1)});
  }
  Skeleton& sk = c.rig.skeleton;
  sk.names = {"upper", "lower", "end"};
  sk.parents = {-1, 0, 1};
  for (float z : {0.0f, c.joint_z, -length_m})
    sk.bind_world.push_back(RigidTransform(glm::quat(1, 0, 0, 0), {0, 0, z}));
  [[maybe_unused]] Status st = sk.Finalize();
  c.rig.limits.assign(3, JointLimitsDeg{});
  c.rig.SetAxesForEveryJoint(c.rig.axes);

  const std::size_t n = m.positions_m.size();
  c.weights.joints.assign(4 * n, 0);
  c.weights.weights.assign(4 * n, 0.0f);
  for (std::size_t v = 0; v < n; ++v) {
    const float z = m.positions_m[v].z;
    const float t =
        std::clamp((c.joint_z - z) / blend_width_m + 0.5f, 0.0f, 1.0f);  // 0 upper, 1 lower
    std::vector<std::pair<int, float>> cand = {{0, 1.0f - t}, {1, t}};
    PackInfluences(cand, 0.0f, &c.weights.joints[4 * v], &c.weights.weights[4 * v]);
  }
  return c;
}

// Signed volume of a closed triangle mesh (divergence theorem).
inline double MeshVolume(std::span<const glm::vec3> p, std::span<const std::uint32_t> idx) {
  double v = 0.0;
  for (std::size_t t = 0; t + 2 < idx.size(); t += 3)
    v += glm::dot(glm::dvec3(p[idx[t]]),
                  glm::cross(glm::dvec3(p[idx[t + 1]]), glm::dvec3(p[idx[t + 2]]))) /
         6.0;
  return v;
}

// Area of the polygon through `ring` (planar-ish loop), via the vector area.
inline double LoopArea(const std::vector<glm::vec3>& ring) {
  glm::dvec3 a(0.0);
  for (std::size_t i = 0; i < ring.size(); ++i)
    a += glm::cross(glm::dvec3(ring[i]), glm::dvec3(ring[(i + 1) % ring.size()]));
  return 0.5 * glm::length(a);
}

}  // namespace handcast::testing
