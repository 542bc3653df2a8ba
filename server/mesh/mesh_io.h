// Writes a mesh with normals as Wavefront OBJ or binary little-endian PLY, vertices in the
// order given. Optional per-vertex scalar (PLY only: property "compression").
#pragma once

#include <span>
#include <string>

#include "core/status.h"
#include "mesh/triangle_mesh.h"

namespace handcast {

// Picks the format from the extension (.obj or .ply); anything else is an error.
Status WriteMesh(const std::string& path, std::span<const glm::vec3> positions,
                 std::span<const glm::vec3> normals, std::span<const std::uint32_t> indices,
                 std::span<const float> vertex_scalar = {});

}  // namespace handcast
