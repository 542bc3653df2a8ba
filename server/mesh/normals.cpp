#include <algorithm>
#include <cassert>
#include <cmath>
#include <glm/geometric.hpp>

#include "mesh/triangle_mesh.h"

namespace handcast {

void ComputeVertexNormals(std::span<const glm::vec3> positions,
                          std::span<const std::uint32_t> indices, std::span<glm::vec3> normals) {
  assert(normals.size() == positions.size());
  std::fill(normals.begin(), normals.end(), glm::vec3(0.0f));
  for (std::size_t t = 0; t + 2 < indices.size(); t += 3) {
    const std::uint32_t a = indices[t], b = indices[t + 1], c = indices[t + 2];
    // The unnormalised cross product is twice the triangle's area along its normal: summing it
    // weights each face by area.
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

}  // namespace handcast
