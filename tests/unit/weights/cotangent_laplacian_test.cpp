#include "weights/cotangent_laplacian.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "mesh/weld.h"
#include "rig/builtin_finger.h"

namespace handcast {
namespace {

// Two triangles over the edge (0, 1) = (0,0,0)-(2,0,0), apexes at (1, ±0.2, 0): both apex angles
// are obtuse (cot = −2.4), so the shared edge is not Delaunay.
TriangleMesh FlatRhombus() {
  TriangleMesh m;
  m.positions_m = {{0, 0, 0}, {2, 0, 0}, {1, 0.2f, 0}, {1, -0.2f, 0}};
  m.indices = {0, 1, 2, 1, 0, 3};
  return m;
}

TEST(CotangentLaplacian, RowsSumToZeroAndMatrixIsSymmetricOnFinger) {
  const Rig rig = MakeBuiltinFinger();
  const WeldedMesh welded = WeldByPosition(rig.mesh);
  const CotangentLaplacian l = BuildCotangentLaplacian(welded.mesh);
  ASSERT_EQ(l.vertex_count, welded.mesh.vertex_count());
  ASSERT_EQ(l.row_begin.size(), l.vertex_count + 1);
  double total_area = 0.0;
  for (std::uint32_t i = 0; i < l.vertex_count; ++i) {
    double sum = 0.0, diagonal = 0.0;
    for (std::uint32_t e = l.row_begin[i]; e < l.row_begin[i + 1]; ++e) {
      sum += l.values[e];
      const std::uint32_t j = l.columns[e];
      if (j == i) {
        diagonal = l.values[e];
      } else {
        EXPECT_LT(l.values[e], 0.0) << "off-diagonal (" << i << ", " << j << ")";
        EXPECT_EQ(l.values[e], l.At(j, i)) << "asymmetric at (" << i << ", " << j << ")";
      }
      if (e > l.row_begin[i]) {
        EXPECT_LT(l.columns[e - 1], j) << "row " << i << " unsorted";
      }
    }
    EXPECT_GT(diagonal, 0.0);
    EXPECT_NEAR(sum, 0.0, 1e-12 * diagonal) << "row " << i;
    EXPECT_GT(l.vertex_area_m2[i], 0.0);
    total_area += l.vertex_area_m2[i];
  }
  // The masses add up to the surface area: the finger is roughly a 10 cm tube of ~6 cm girth.
  EXPECT_GT(total_area, 0.004);
  EXPECT_LT(total_area, 0.008);
  // A closed triangle mesh has E = 3F / 2.
  EXPECT_EQ(l.edge_count, welded.mesh.triangle_count() * 3 / 2);
}

TEST(CotangentLaplacian, IsPositiveSemiDefiniteWithConstantsInTheKernel) {
  const Rig rig = MakeBuiltinFinger();
  const CotangentLaplacian l = BuildCotangentLaplacian(WeldByPosition(rig.mesh).mesh);
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  std::vector<double> x(l.vertex_count);
  for (int trial = 0; trial < 20; ++trial) {
    for (double& v : x) v = normal(rng);
    double xlx = 0.0, xx = 0.0;
    for (std::uint32_t i = 0; i < l.vertex_count; ++i) {
      for (std::uint32_t e = l.row_begin[i]; e < l.row_begin[i + 1]; ++e)
        xlx += x[i] * l.values[e] * x[l.columns[e]];
      xx += x[i] * x[i];
    }
    EXPECT_GT(xlx, 1e-6 * xx);  // random vectors are far from the constants
  }
}

TEST(CotangentLaplacian, MatchesHandComputedCotangentsAndAreas) {
  // Unit square split along its diagonal (0, 2): the diagonal faces two right angles
  // (cot 90° = 0, clamped to the minimum weight); each side faces 45° (cot = 1, weight ½).
  TriangleMesh m;
  m.positions_m = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.indices = {0, 1, 2, 0, 2, 3};
  const CotangentLaplacian l = BuildCotangentLaplacian(m);
  EXPECT_NEAR(l.At(0, 1), -0.5, 1e-12);
  EXPECT_NEAR(l.At(1, 2), -0.5, 1e-12);
  EXPECT_NEAR(l.At(2, 3), -0.5, 1e-12);
  EXPECT_NEAR(l.At(3, 0), -0.5, 1e-12);
  EXPECT_NEAR(l.At(0, 2), -1e-6, 1e-12);
  EXPECT_EQ(l.At(1, 3), 0.0);  // not an edge
  EXPECT_NEAR(l.At(0, 0), 1.0 + 1e-6, 1e-12);
  EXPECT_NEAR(l.At(1, 1), 1.0, 1e-12);
  EXPECT_NEAR(l.vertex_area_m2[0], 1.0 / 3.0, 1e-12);  // two triangles of ½
  EXPECT_NEAR(l.vertex_area_m2[1], 1.0 / 6.0, 1e-12);
  EXPECT_EQ(l.edge_count, 5u);
}

TEST(CotangentLaplacian, ClampsNegativeEdgeWeightsOfObtuseTriangles) {
  const CotangentLaplacian clamped = BuildCotangentLaplacian(FlatRhombus());
  EXPECT_EQ(clamped.clamped_edges, 1u);
  EXPECT_NEAR(clamped.At(0, 1), -1e-6, 1e-15);

  CotangentLaplacianOptions raw;
  raw.min_edge_weight = -std::numeric_limits<double>::infinity();
  const CotangentLaplacian exact = BuildCotangentLaplacian(FlatRhombus(), raw);
  EXPECT_EQ(exact.clamped_edges, 0u);
  // w_01 = ½(cot α + cot β) = ½(−2.4 − 2.4).
  EXPECT_NEAR(exact.At(0, 1), 2.4, 1e-5);
}

TEST(CotangentLaplacian, SkipsCollinearTrianglesAndClampsSlivers) {
  TriangleMesh m;
  m.positions_m = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {0, 1, 0}};
  m.indices = {0, 1, 2, 0, 1, 3, 1, 1, 3};  // collinear, proper, repeated corner
  const CotangentLaplacian l = BuildCotangentLaplacian(m);
  EXPECT_EQ(l.edge_count, 3u);
  EXPECT_EQ(l.At(0, 2), 0.0);
  EXPECT_EQ(l.vertex_area_m2[2], 0.0);
  EXPECT_EQ(l.row_begin[3] - l.row_begin[2], 1u);  // vertex 2: only its (zero) diagonal

  // A sliver: apex 1e-6 above a unit base; its apex angle is ~180°, its base angles ~1e-6 rad.
  TriangleMesh sliver;
  sliver.positions_m = {{0, 0, 0}, {1, 0, 0}, {0.5f, 1e-6f, 0}};
  sliver.indices = {0, 1, 2};
  const CotangentLaplacian s = BuildCotangentLaplacian(sliver);
  EXPECT_EQ(s.clamped_cotangents, 3u);
  for (double v : s.values) EXPECT_TRUE(std::isfinite(v));
  EXPECT_NEAR(s.At(0, 2), -500.0, 1e-9);
}

}  // namespace
}  // namespace handcast
