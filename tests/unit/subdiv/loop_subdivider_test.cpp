#include "subdiv/loop_subdivider.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/mat3x3.hpp>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "mesh/weld.h"
#include "rig/builtin_finger.h"
#include "rig/rig_config.h"
#include "support/assets.h"
#include "support/test_meshes.h"

namespace handcast {
namespace {

using Edge = std::pair<std::uint32_t, std::uint32_t>;

// Undirected edge -> number of triangles using it.
std::map<Edge, int> EdgeUse(std::span<const std::uint32_t> idx) {
  std::map<Edge, int> use;
  for (std::size_t t = 0; t + 2 < idx.size(); t += 3)
    for (int e = 0; e < 3; ++e) {
      const std::uint32_t a = idx[t + e], b = idx[t + (e + 1) % 3];
      ++use[{std::min(a, b), std::max(a, b)}];
    }
  return use;
}

// Every edge on exactly two triangles, once in each direction: closed and consistently wound.
::testing::AssertionResult IsClosedAndOriented(std::span<const std::uint32_t> idx) {
  std::map<Edge, int> directed;
  for (std::size_t t = 0; t + 2 < idx.size(); t += 3)
    for (int e = 0; e < 3; ++e) ++directed[{idx[t + e], idx[t + (e + 1) % 3]}];
  for (const auto& [edge, count] : directed) {
    if (count != 1)
      return ::testing::AssertionFailure() << "directed edge " << edge.first << "-" << edge.second
                                           << " used " << count << " times";
    if (!directed.contains({edge.second, edge.first}))
      return ::testing::AssertionFailure()
             << "edge " << edge.first << "-" << edge.second << " is on one triangle only (a tear)";
  }
  return ::testing::AssertionSuccess();
}

TriangleMesh WeldedFinger() { return WeldByPosition(MakeBuiltinFinger().mesh).mesh; }

// The WebXR right hand as the asset has it (1360 vertices, split at seams).
StatusOr<TriangleMesh> AssetHand() {
  auto r = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
  if (!r.ok()) return r.status();
  return r->rig.mesh;
}

#define SKIP_WITHOUT_HAND(hand) \
  HANDCAST_REQUIRE_ASSET((hand).ok(), (hand).status().ToString() << " (run scripts/setup.sh)")

// A unit square in z = 0 cut into n x n cells, two triangles each, counter-clockwise from +z.
TriangleMesh FlatGrid(int n) {
  TriangleMesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      m.positions_m.emplace_back(static_cast<float>(i) / static_cast<float>(n),
                                 static_cast<float>(j) / static_cast<float>(n), 0.0f);
  auto v = [n](int i, int j) { return static_cast<std::uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      m.indices.insert(m.indices.end(), {v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j),
                                         v(i + 1, j + 1), v(i, j + 1)});
  return m;
}

std::vector<glm::vec3> Refined(const LoopSubdivider& s, std::span<const glm::vec3> coarse) {
  std::vector<glm::vec3> fine(s.fine_vertex_count());
  s.Refine(coarse, fine);
  return fine;
}

LoopSubdivider MustCreate(const TriangleMesh& m, int level) {
  auto s = LoopSubdivider::Create(m, level);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return std::move(s).value();
}

// After one Loop step of a closed mesh: V' = V + E, E' = 2E + 3F, F' = 4F.
void ExpectClosedFormCounts(const TriangleMesh& coarse, const char* what) {
  ASSERT_TRUE(IsClosedAndOriented(coarse.indices)) << what;
  std::size_t v = coarse.vertex_count(), e = EdgeUse(coarse.indices).size(),
              f = coarse.triangle_count();
  for (int level = 1; level <= 3; ++level) {
    const std::size_t v1 = v + e, e1 = 2 * e + 3 * f, f1 = 4 * f;
    v = v1, e = e1, f = f1;
    const LoopSubdivider s = MustCreate(coarse, level);
    EXPECT_EQ(s.level(), level);
    EXPECT_EQ(s.coarse_vertex_count(), coarse.vertex_count()) << what;
    EXPECT_EQ(s.fine_vertex_count(), v) << what << " level " << level;
    EXPECT_EQ(s.fine_triangle_count(), f) << what << " level " << level;
    ASSERT_EQ(s.fine_indices().size(), 3 * f) << what << " level " << level;
    EXPECT_EQ(EdgeUse(s.fine_indices()).size(), e) << what << " level " << level;
    EXPECT_TRUE(std::all_of(s.fine_indices().begin(), s.fine_indices().end(),
                            [&](std::uint32_t i) { return i < s.fine_vertex_count(); }));
  }
}

TEST(LoopSubdivider, CountsFollowTheClosedFormOnTheFinger) {
  const TriangleMesh finger = WeldedFinger();
  ASSERT_GT(finger.vertex_count(), 1000u);
  ExpectClosedFormCounts(finger, "finger");
}

TEST(LoopSubdivider, CountsFollowTheClosedFormOnTheWebXrHand) {
  const auto hand = AssetHand();
  SKIP_WITHOUT_HAND(hand);
  const TriangleMesh welded = WeldByPosition(*hand).mesh;
  ASSERT_EQ(welded.vertex_count(), 1159u);
  ExpectClosedFormCounts(welded, "webxr hand");
  // Hard numbers for level 1, so a change in the asset or the weld shows up here.
  const std::size_t e = EdgeUse(welded.indices).size();
  EXPECT_EQ(MustCreate(welded, 1).fine_vertex_count(), 1159u + e);
}

TEST(LoopSubdivider, WeldedHandStaysClosedAtLevelTwo) {
  const auto hand = AssetHand();
  SKIP_WITHOUT_HAND(hand);
  const LoopSubdivider s = MustCreate(WeldByPosition(*hand).mesh, 2);
  EXPECT_TRUE(IsClosedAndOriented(s.fine_indices()));
  // Every fine vertex is on some triangle.
  std::vector<bool> used(s.fine_vertex_count(), false);
  for (std::uint32_t i : s.fine_indices()) used[i] = true;
  EXPECT_EQ(std::count(used.begin(), used.end(), false), 0);
}

TEST(LoopSubdivider, UnweldedHandTearsOpenAtItsSeams) {
  // The reason for welding (docs/algorithms.md#seams): the asset's split vertices are boundaries.
  const auto hand = AssetHand();
  SKIP_WITHOUT_HAND(hand);
  const LoopSubdivider s = MustCreate(*hand, 1);
  int boundary = 0;
  for (const auto& [edge, count] : EdgeUse(s.fine_indices())) boundary += count == 1;
  EXPECT_GT(boundary, 100);
}

TEST(LoopSubdivider, KeepsOrientationAndShrinksALittle) {
  const TriangleMesh finger = WeldedFinger();
  const double coarse_volume = testing::MeshVolume(finger.positions_m, finger.indices);
  ASSERT_GT(coarse_volume, 0.0);
  double previous = coarse_volume;
  for (int level = 1; level <= 3; ++level) {
    const LoopSubdivider s = MustCreate(finger, level);
    const std::vector<glm::vec3> fine = Refined(s, finger.positions_m);
    const double ratio = testing::MeshVolume(fine, s.fine_indices()) / coarse_volume;
    EXPECT_GT(ratio, 0.85) << "level " << level;
    EXPECT_LT(ratio, 1.0) << "level " << level;
    const double volume = ratio * coarse_volume;
    EXPECT_LT(volume, previous) << "level " << level << " should shrink toward the limit surface";
    previous = volume;
  }
}

TEST(LoopSubdivider, KeepsOrientationOnTheWebXrHand) {
  const auto hand = AssetHand();
  SKIP_WITHOUT_HAND(hand);
  const TriangleMesh welded = WeldByPosition(*hand).mesh;
  const double coarse_volume = testing::MeshVolume(welded.positions_m, welded.indices);
  ASSERT_GT(coarse_volume, 0.0);
  const LoopSubdivider s = MustCreate(welded, 2);
  const double ratio =
      testing::MeshVolume(Refined(s, welded.positions_m), s.fine_indices()) / coarse_volume;
  EXPECT_GT(ratio, 0.8);
  EXPECT_LT(ratio, 1.0);
}

TEST(LoopSubdivider, MatchesLoopsWeightsOnATetrahedron) {
  // Valence 3 everywhere: vertex rule (1 - 3 b) v + b sum(neighbours) with Loop's
  // b = (5/8 - (3/8 + cos(2 pi / 3) / 4)^2) / 3 = 3/16; edge rule 3/8 (a + b) + 1/8 (c + d).
  TriangleMesh tet;
  tet.positions_m = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  tet.indices = {0, 1, 2, 0, 2, 3, 0, 3, 1, 1, 3, 2};
  ASSERT_TRUE(IsClosedAndOriented(tet.indices));
  ASSERT_GT(testing::MeshVolume(tet.positions_m, tet.indices), 0.0);
  const LoopSubdivider s = MustCreate(tet, 1);
  ASSERT_EQ(s.fine_vertex_count(), 10u);
  const std::vector<glm::vec3> fine = Refined(s, tet.positions_m);
  glm::vec3 sum(0.0f);
  for (const auto& p : tet.positions_m) sum += p;
  // Children of coarse vertices come first, in coarse order.
  for (std::size_t i = 0; i < 4; ++i) {
    const glm::vec3 expected =
        (7.0f / 16.0f) * tet.positions_m[i] + (3.0f / 16.0f) * (sum - tet.positions_m[i]);
    EXPECT_LT(glm::distance(fine[i], expected), 1e-6f) << "vertex " << i;
  }
  // Then one per edge, in some order: match each against the six edge points.
  std::vector<glm::vec3> edge_points;
  for (std::size_t a = 0; a < 4; ++a)
    for (std::size_t b = a + 1; b < 4; ++b) {
      const glm::vec3 ab = tet.positions_m[a] + tet.positions_m[b];
      edge_points.push_back(0.375f * ab + 0.125f * (sum - ab));
    }
  for (std::size_t i = 4; i < 10; ++i) {
    float best = 1e9f;
    for (const auto& q : edge_points) best = std::min(best, glm::distance(fine[i], q));
    EXPECT_LT(best, 1e-6f) << "fine vertex " << i;
  }
  EXPECT_TRUE(IsClosedAndOriented(s.fine_indices()));
  EXPECT_GT(testing::MeshVolume(fine, s.fine_indices()), 0.0);
}

TEST(LoopSubdivider, FlatGridStaysFlatAndInsideItsBorder) {
  const TriangleMesh grid = FlatGrid(6);
  for (int level = 1; level <= 3; ++level) {
    const LoopSubdivider s = MustCreate(grid, level);
    EXPECT_EQ(s.fine_triangle_count(), grid.triangle_count() << (2 * level));
    const std::vector<glm::vec3> fine = Refined(s, grid.positions_m);
    for (const auto& p : fine) {
      ASSERT_NEAR(p.z, 0.0f, 1e-7f);
      ASSERT_GE(p.x, -1e-6f);
      ASSERT_LE(p.x, 1.0f + 1e-6f);
      ASSERT_GE(p.y, -1e-6f);
      ASSERT_LE(p.y, 1.0f + 1e-6f);
    }
    // Fine vertex i < V descends from coarse vertex i; an interior vertex of a regular flat grid
    // is a fixed point of the vertex rule (its six neighbours are symmetric about it).
    for (int j = 1; j < 6; ++j)
      for (int i = 1; i < 6; ++i) {
        const std::size_t v = static_cast<std::size_t>(j * 7 + i);
        ASSERT_LT(glm::distance(fine[v], grid.positions_m[v]), 1e-6f)
            << "vertex " << v << " level " << level;
      }
    // The border is a crease (a cubic B-spline of the coarse border): a single loop of
    // 4 * 6 * 2^level edges, each on one triangle. Its vertices stay on the square's sides
    // except within one coarse cell of a corner, which VTX_BOUNDARY_EDGE_ONLY rounds off.
    int border_edges = 0, rounded = 0;
    for (const auto& [edge, count] : EdgeUse(s.fine_indices())) {
      ASSERT_LE(count, 2);
      if (count != 1) continue;
      ++border_edges;
      for (std::uint32_t v : {edge.first, edge.second}) {
        const glm::vec3& p = fine[v];
        if (std::min({p.x, 1.0f - p.x, p.y, 1.0f - p.y}) < 1e-6f) continue;
        ++rounded;
        const float to_corner = std::max(std::min(p.x, 1.0f - p.x), std::min(p.y, 1.0f - p.y));
        EXPECT_LE(to_corner, 1.0f / 6.0f + 1e-6f) << "border vertex " << v << " left the border";
      }
    }
    EXPECT_GT(rounded, 0) << "corners should be smoothed, not kept sharp";
    EXPECT_EQ(border_edges, 4 * 6 << level);
  }
}

TEST(LoopSubdivider, TiltedPlaneStaysPlanar) {
  TriangleMesh grid = FlatGrid(5);
  const glm::vec3 normal = glm::normalize(glm::vec3(0.3f, -0.5f, 0.8f));
  const glm::mat3 rot =
      glm::mat3(glm::rotate(glm::mat4(1.0f), std::acos(normal.z),
                            glm::normalize(glm::cross(glm::vec3(0, 0, 1), normal))));
  for (auto& p : grid.positions_m) p = rot * p + glm::vec3(0.2f, 0.1f, -0.3f);
  const float d = glm::dot(normal, grid.positions_m[0]);
  for (const auto& p : grid.positions_m) ASSERT_NEAR(glm::dot(normal, p), d, 1e-6f);
  const LoopSubdivider s = MustCreate(grid, 2);
  for (const auto& p : Refined(s, grid.positions_m)) EXPECT_NEAR(glm::dot(normal, p), d, 2e-6f);
}

TEST(LoopSubdivider, IsAffineInvariant) {
  // Stencil weights sum to 1, so refining A p equals A applied to the refined p.
  const TriangleMesh finger = WeldedFinger();
  const glm::mat3 linear =
      glm::mat3(glm::rotate(glm::mat4(1.0f), 0.7f, glm::normalize(glm::vec3(1, 2, 3)))) *
      glm::mat3(1.3f, 0.2f, 0.0f, 0.0f, 0.8f, 0.1f, 0.0f, 0.0f, 1.1f);
  const glm::vec3 shift(0.05f, -0.02f, 0.03f);
  std::vector<glm::vec3> moved;
  for (const auto& p : finger.positions_m) moved.push_back(linear * p + shift);
  for (int level = 1; level <= 3; ++level) {
    const LoopSubdivider s = MustCreate(finger, level);
    const std::vector<glm::vec3> a = Refined(s, moved);
    const std::vector<glm::vec3> b = Refined(s, finger.positions_m);
    float worst = 0.0f;
    for (std::size_t i = 0; i < a.size(); ++i)
      worst = std::max(worst, glm::distance(a[i], linear * b[i] + shift));
    EXPECT_LT(worst, 1e-6f) << "level " << level;
  }
}

TEST(LoopSubdivider, RefinesScalarAndWideAttributesWithTheSameStencils) {
  const TriangleMesh finger = WeldedFinger();
  const LoopSubdivider s = MustCreate(finger, 2);
  const std::size_t n = finger.vertex_count(), m = s.fine_vertex_count();

  // A constant stays constant (weights sum to 1).
  std::vector<float> ones(n, 1.0f), fine_ones(m, -1.0f);
  s.RefineAttribute(ones, fine_ones, 1);
  for (float f : fine_ones) ASSERT_NEAR(f, 1.0f, 1e-6f);

  // Positions as a stride-3 attribute give exactly Refine's result.
  const std::span<const float> flat(&finger.positions_m[0].x, 3 * n);
  std::vector<float> fine_flat(3 * m);
  s.RefineAttribute(flat, fine_flat, 3);
  const std::vector<glm::vec3> fine = Refined(s, finger.positions_m);
  for (std::size_t i = 0; i < m; ++i)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(fine_flat[3 * i + c], fine[i][c]) << i;

  // Stride 4: (z, 2, x, y) is refined per channel.
  std::vector<float> wide(4 * n), fine_wide(4 * m);
  for (std::size_t i = 0; i < n; ++i) {
    const glm::vec3& p = finger.positions_m[i];
    wide[4 * i] = p.z, wide[4 * i + 1] = 2.0f, wide[4 * i + 2] = p.x, wide[4 * i + 3] = p.y;
  }
  s.RefineAttribute(wide, fine_wide, 4);
  for (std::size_t i = 0; i < m; ++i) {
    ASSERT_NEAR(fine_wide[4 * i], fine[i].z, 1e-7f);
    ASSERT_NEAR(fine_wide[4 * i + 1], 2.0f, 2e-6f);
    ASSERT_NEAR(fine_wide[4 * i + 2], fine[i].x, 1e-7f);
    ASSERT_NEAR(fine_wide[4 * i + 3], fine[i].y, 1e-7f);
  }
}

TEST(LoopSubdivider, LevelZeroIsAnExactCopy) {
  const TriangleMesh finger = WeldedFinger();
  const LoopSubdivider s = MustCreate(finger, 0);
  EXPECT_EQ(s.level(), 0);
  EXPECT_EQ(s.fine_vertex_count(), finger.vertex_count());
  EXPECT_TRUE(std::equal(s.fine_indices().begin(), s.fine_indices().end(), finger.indices.begin(),
                         finger.indices.end()));
  std::vector<glm::vec3> fine(finger.vertex_count(), glm::vec3(-1.0f));
  s.Refine(finger.positions_m, fine);
  EXPECT_EQ(fine, finger.positions_m);
  std::vector<float> attr(finger.vertex_count()), fine_attr(finger.vertex_count());
  for (std::size_t i = 0; i < attr.size(); ++i) attr[i] = static_cast<float>(i) * 0.37f;
  s.RefineAttribute(attr, fine_attr, 1);
  EXPECT_EQ(fine_attr, attr);
}

TEST(LoopSubdivider, SurvivesAMove) {
  const TriangleMesh finger = WeldedFinger();
  LoopSubdivider a = MustCreate(finger, 1);
  const std::vector<glm::vec3> before = Refined(a, finger.positions_m);
  LoopSubdivider b(std::move(a));
  EXPECT_EQ(Refined(b, finger.positions_m), before);
  LoopSubdivider c = MustCreate(FlatGrid(2), 2);
  c = std::move(b);
  EXPECT_EQ(c.fine_vertex_count(), before.size());
  EXPECT_EQ(Refined(c, finger.positions_m), before);
}

TEST(LoopSubdivider, RefusesBadLevelsAndBadMeshesWithAMessage) {
  const TriangleMesh finger = WeldedFinger();
  for (int level : {-1, 5}) {
    auto s = LoopSubdivider::Create(finger, level);
    ASSERT_FALSE(s.ok()) << level;
    EXPECT_EQ(s.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(s.status().message().find("level " + std::to_string(level)), std::string::npos)
        << s.status().message();
    EXPECT_NE(s.status().message().find("0..4"), std::string::npos) << s.status().message();
  }

  TriangleMesh bad = finger;
  bad.indices[7] = static_cast<std::uint32_t>(finger.vertex_count());
  auto out_of_range = LoopSubdivider::Create(bad, 1);
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_EQ(out_of_range.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(out_of_range.status().message().find("triangle 2 uses vertex " +
                                                 std::to_string(finger.vertex_count())),
            std::string::npos)
      << out_of_range.status().message();

  TriangleMesh degenerate = finger;
  degenerate.indices[4] = degenerate.indices[3];
  auto deg = LoopSubdivider::Create(degenerate, 2);
  ASSERT_FALSE(deg.ok());
  EXPECT_NE(deg.status().message().find("triangle 1 is degenerate"), std::string::npos)
      << deg.status().message();

  TriangleMesh ragged = finger;
  ragged.indices.pop_back();
  auto rag = LoopSubdivider::Create(ragged, 1);
  ASSERT_FALSE(rag.ok());
  EXPECT_NE(rag.status().message().find("multiple of 3"), std::string::npos)
      << rag.status().message();

  auto empty = LoopSubdivider::Create(TriangleMesh{}, 1);
  ASSERT_FALSE(empty.ok());
  EXPECT_NE(empty.status().message().find("no triangles"), std::string::npos);
}

TEST(LoopSubdivider, RefusesNonManifoldAndInconsistentlyWoundMeshes) {
  // OpenSubdiv would refine these, with creases where the hand has none; we refuse them.
  TriangleMesh fin;  // three triangles on edge 0-1
  fin.positions_m = {{0, 0, 0}, {1, 0, 0}, {0.5f, 1, 0}, {0.5f, -1, 0}, {0.5f, 0, 1}};
  fin.indices = {0, 1, 2, 1, 0, 3, 0, 1, 4};
  auto s = LoopSubdivider::Create(fin, 1);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find("edge 0-1 is shared by 3 triangles"), std::string::npos)
      << s.status().message();
  EXPECT_TRUE(LoopSubdivider::Create(fin, 0).ok()) << "level 0 (subdivision off) passes it through";

  TriangleMesh flipped = WeldedFinger();
  std::swap(flipped.indices[3 * 10], flipped.indices[3 * 10 + 1]);
  auto f = LoopSubdivider::Create(flipped, 1);
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("inconsistent orientation"), std::string::npos)
      << f.status().message();
  EXPECT_NE(f.status().message().find("10"), std::string::npos) << f.status().message();

  // A vertex on no triangle is harmless: it is carried to the fine mesh unchanged.
  TriangleMesh loose = FlatGrid(2);
  loose.positions_m.emplace_back(5.0f, 6.0f, 7.0f);
  auto l = LoopSubdivider::Create(loose, 2);
  ASSERT_TRUE(l.ok()) << l.status().ToString();
  EXPECT_EQ(Refined(*l, loose.positions_m)[loose.vertex_count() - 1], glm::vec3(5.0f, 6.0f, 7.0f));
}

}  // namespace
}  // namespace handcast
