#include <gtest/gtest.h>

#include <glm/geometric.hpp>

#include "core/file_io.h"
#include "mesh/mesh_io.h"
#include "mesh/triangle_mesh.h"
#include "mesh/weld.h"

namespace handcast {
namespace {

TEST(Weld, MergesCoincidentVerticesAndMapsBack) {
  TriangleMesh m;
  // Two triangles sharing an edge, written with the shared corners duplicated (a UV seam).
  m.positions_m = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.indices = {0, 1, 2, 3, 4, 5};
  const WeldedMesh w = WeldByPosition(m);
  EXPECT_EQ(w.mesh.vertex_count(), 4u);
  EXPECT_EQ(w.mesh.triangle_count(), 2u);
  EXPECT_EQ(w.welded_from_vertex[1], w.welded_from_vertex[3]);
  EXPECT_EQ(w.welded_from_vertex[2], w.welded_from_vertex[5]);
  EXPECT_NE(w.welded_from_vertex[0], w.welded_from_vertex[4]);
  for (std::size_t v = 0; v < m.vertex_count(); ++v)
    EXPECT_EQ(w.mesh.positions_m[w.welded_from_vertex[v]], m.positions_m[v]);
  EXPECT_EQ(w.vertex_from_welded[w.welded_from_vertex[3]], 1u);
}

TEST(Weld, DropsTrianglesThatCollapse) {
  TriangleMesh m;
  m.positions_m = {{0, 0, 0}, {0, 0, 0}, {0, 1, 0}};
  m.indices = {0, 1, 2};
  EXPECT_EQ(WeldByPosition(m).mesh.triangle_count(), 0u);
}

TEST(Normals, AreaWeightedAndUnit) {
  std::vector<glm::vec3> p = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  std::vector<std::uint32_t> idx = {0, 1, 2, 0, 1, 3};  // z-up and y-down faces (X x Z = -Y)
  std::vector<glm::vec3> n(4);
  ComputeVertexNormals(p, idx, n);
  EXPECT_NEAR(glm::distance(n[0], glm::normalize(glm::vec3(0, -1, 1))), 0.0f, 1e-6f);
  EXPECT_NEAR(glm::distance(n[2], glm::vec3(0, 0, 1)), 0.0f, 1e-6f);
  EXPECT_NEAR(glm::distance(n[3], glm::vec3(0, -1, 0)), 0.0f, 1e-6f);
}

TEST(MeshIo, WritesObjAndPlyWithNormals) {
  const std::vector<glm::vec3> p = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const std::vector<glm::vec3> n = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
  const std::vector<std::uint32_t> idx = {0, 1, 2};
  const std::string dir = ::testing::TempDir();
  ASSERT_TRUE(WriteMesh(dir + "/t.obj", p, n, idx).ok());
  auto obj = ReadFileToString(dir + "/t.obj");
  ASSERT_TRUE(obj.ok());
  EXPECT_NE(obj->find("v 1 0 0\n"), std::string::npos);
  EXPECT_NE(obj->find("vn 0 0 1\n"), std::string::npos);
  EXPECT_NE(obj->find("f 1//1 2//2 3//3\n"), std::string::npos);
  ASSERT_TRUE(WriteMesh(dir + "/t.ply", p, n, idx).ok());
  auto ply = ReadFileToString(dir + "/t.ply");
  ASSERT_TRUE(ply.ok());
  const std::size_t header = ply->find("end_header\n") + 11;
  EXPECT_EQ(ply->size() - header, 3 * 24 + (1 + 12));
  EXPECT_FALSE(WriteMesh(dir + "/t.stl", p, n, idx).ok());
}

}  // namespace
}  // namespace handcast
