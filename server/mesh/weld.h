// Welding by position. glTF splits a vertex wherever its normal or UV differs (the WebXR hand:
// 1360 vertices at 1159 positions). Anything that diffuses or refines over connectivity (heat
// weights, Loop subdivision, the stretch field, wrinkle radiation) runs on the welded surface
// and maps its results back with `welded_from_vertex`.
#pragma once

#include <cstdint>
#include <vector>

#include "mesh/triangle_mesh.h"

namespace handcast {

struct WeldedMesh {
  TriangleMesh mesh;  // welded positions and triangles (no normals); degenerate triangles dropped
  std::vector<std::uint32_t> welded_from_vertex;  // asset vertex -> welded vertex
  std::vector<std::uint32_t> vertex_from_welded;  // welded vertex -> its first asset vertex
};

// Merges vertices closer than `tolerance_m` (grid hashing, so O(n)). Triangles that collapse
// (two corners welded together) are dropped.
WeldedMesh WeldByPosition(const TriangleMesh& mesh, float tolerance_m = 1e-7f);

}  // namespace handcast
