#include "weights/bone_visibility.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "mesh/weld.h"
#include "rig/builtin_finger.h"

namespace handcast {
namespace {

// The finger's axis from the MCP (z = 0) to the PIP (z = -0.045); the surface there is about
// 10 mm from it.
constexpr BoneSegment kProximalAxis{{0, 0, 0}, {0, 0, -0.045f}, 2};
// Parallel to the axis, 3 mm outside the finger's +x side (half-width 10.5 -> 9 mm).
constexpr BoneSegment kOutsideRod{{0.0135f, 0, 0}, {0.0120f, 0, -0.045f}, 7};

TriangleMesh FingerSurface() { return WeldByPosition(MakeBuiltinFinger().mesh).mesh; }

TEST(DistanceToSegment, ProjectsAndClampsToTheEnds) {
  glm::dvec3 q;
  EXPECT_DOUBLE_EQ(DistanceToSegment({1, 2, 0}, {0, 0, 0}, {4, 0, 0}, &q), 2.0);
  EXPECT_EQ(q, glm::dvec3(1, 0, 0));
  EXPECT_DOUBLE_EQ(DistanceToSegment({-3, 4, 0}, {0, 0, 0}, {4, 0, 0}, &q), 5.0);
  EXPECT_EQ(q, glm::dvec3(0, 0, 0));
  EXPECT_DOUBLE_EQ(DistanceToSegment({7, 0, 4}, {0, 0, 0}, {4, 0, 0}), 5.0);
  EXPECT_DOUBLE_EQ(DistanceToSegment({0, 3, 4}, {0, 0, 0}, {0, 0, 0}), 5.0);  // a point
}

TEST(BoneVisibility, BoneOutsideTheSurfaceIsNeverVisible) {
  const TriangleMesh surface = FingerSurface();
  const BoneSegment segments[] = {kProximalAxis, kOutsideRod};
  BoneVisibilityOptions blind;
  blind.visibility = false;
  const auto without = FindNearestVisibleBones(surface, segments, blind);
  const auto with = FindNearestVisibleBones(surface, segments, {});
  ASSERT_TRUE(without.ok()) << without.status().ToString();
  ASSERT_TRUE(with.ok()) << with.status().ToString();
  EXPECT_EQ(without->rays_cast, 0u);
  EXPECT_GT(with->rays_cast, surface.vertex_count());  // the rod's side costs two rays

  std::size_t rod_nearest = 0;
  for (std::size_t v = 0; v < surface.vertex_count(); ++v) {
    ASSERT_EQ(with->JointsOf(v).size(), 1u) << "vertex " << v;
    EXPECT_EQ(with->JointsOf(v)[0], 2) << "vertex " << v << " sees the outside rod";
    const glm::dvec3 p(surface.positions_m[v]);
    EXPECT_NEAR(
        with->distance_m[v],
        DistanceToSegment(p, glm::dvec3(kProximalAxis.from_m), glm::dvec3(kProximalAxis.to_m)),
        1e-12);
    if (without->JointsOf(v)[0] == 7) ++rod_nearest;
  }
  // Without visibility the rod is nearest to the whole +x flank of the proximal phalanx.
  EXPECT_GT(rod_nearest, 100u);
  EXPECT_EQ(with->vertices_seeing_no_bone, 0u);
}

TEST(BoneVisibility, InsideOutMeshGivesTheSameAnswer) {
  TriangleMesh surface = FingerSurface();
  const BoneSegment segments[] = {kProximalAxis, kOutsideRod};
  const auto outward = FindNearestVisibleBones(surface, segments, {});
  for (std::size_t t = 0; t < surface.triangle_count(); ++t)
    std::swap(surface.indices[3 * t + 1], surface.indices[3 * t + 2]);
  const auto inward = FindNearestVisibleBones(surface, segments, {});
  ASSERT_TRUE(outward.ok() && inward.ok());
  EXPECT_EQ(outward->joints, inward->joints);
  EXPECT_EQ(outward->distance_m, inward->distance_m);
}

TEST(BoneVisibility, NoVisibleBoneLeavesTheVertexEmpty) {
  const TriangleMesh surface = FingerSurface();
  const BoneSegment segments[] = {kOutsideRod};
  const auto nearest = FindNearestVisibleBones(surface, segments, {});
  ASSERT_TRUE(nearest.ok());
  EXPECT_EQ(nearest->vertices_seeing_no_bone, surface.vertex_count());
  EXPECT_TRUE(nearest->joints.empty());
  for (double d : nearest->distance_m) EXPECT_TRUE(std::isinf(d));
}

TEST(BoneVisibility, TiesShareTheVertexAndAJointIsListedOnce) {
  const TriangleMesh surface = FingerSurface();
  // Joint 3 owns a copy of the axis (a tie everywhere on the phalanx); joint 2 owns the axis
  // twice, as the WebXR wrist owns five metacarpal segments.
  BoneSegment copy = kProximalAxis;
  copy.joint = 3;
  const BoneSegment segments[] = {kProximalAxis, copy, kProximalAxis};
  const auto nearest = FindNearestVisibleBones(surface, segments, {});
  ASSERT_TRUE(nearest.ok());
  for (std::size_t v = 0; v < surface.vertex_count(); ++v) {
    auto joints = std::vector<int>(nearest->JointsOf(v).begin(), nearest->JointsOf(v).end());
    std::sort(joints.begin(), joints.end());
    EXPECT_EQ(joints, (std::vector<int>{2, 3})) << "vertex " << v;
  }
}

TEST(BoneVisibility, ReportsProgressUpToOne) {
  const TriangleMesh surface = FingerSurface();
  const BoneSegment segments[] = {kProximalAxis};
  std::vector<double> reported;
  ASSERT_TRUE(FindNearestVisibleBones(surface, segments, {}, [&](double f) {
                reported.push_back(f);
              }).ok());
  ASSERT_FALSE(reported.empty());
  EXPECT_TRUE(std::is_sorted(reported.begin(), reported.end()));
  EXPECT_DOUBLE_EQ(reported.back(), 1.0);
}

}  // namespace
}  // namespace handcast
