// The scatter formula the pipeline ran before VertexNormalPlan (server/mesh/normals.cpp until
// issue 11), kept for the tests (the reference every normal is checked against) and the
// benchmark (its baseline): zero, add each triangle's unnormalised cross product (twice its area
// along its normal) to its three corners, normalise.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <glm/geometric.hpp>
#include <glm/vec3.hpp>
#include <span>

namespace handcast::reference {

// `normals` has positions.size() entries; it allocates nothing.
inline void ScatterNormals(std::span<const glm::vec3> positions,
                           std::span<const std::uint32_t> indices, std::span<glm::vec3> normals) {
  std::fill(normals.begin(), normals.end(), glm::vec3(0.0f));
  for (std::size_t t = 0; t + 2 < indices.size(); t += 3) {
    const std::uint32_t a = indices[t], b = indices[t + 1], c = indices[t + 2];
    const glm::vec3 n = glm::cross(positions[b] - positions[a], positions[c] - positions[a]);
    normals[a] += n;
    normals[b] += n;
    normals[c] += n;
  }
  for (glm::vec3& n : normals) {
    const float len2 = glm::dot(n, n);
    if (len2 > 0.0f) n *= 1.0f / std::sqrt(len2);
  }
}

}  // namespace handcast::reference
