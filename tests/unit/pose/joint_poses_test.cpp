// Joint poses (WebXR style) to angles: FK of known angles on the WebXR rig, expressed as the world
// joint poses a headset would report, converted back: the same angles (away from the flexion
// singularity) and the same joint transforms and skinned mesh (everywhere), to float error.
#include "pose/joint_poses.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <glm/geometric.hpp>
#include <limits>
#include <random>

#include "pose/forward_kinematics.h"
#include "rig/rig_config.h"
#include "support/assets.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

const Rig* WebXrRig() {
  static const StatusOr<LoadedRig> loaded = LoadRig(test::RigPath("webxr-right.json"));
  return loaded.ok() ? &loaded->rig : nullptr;
}

std::vector<glm::mat4> Posed(const Rig& rig, const JointSample& s) {
  std::vector<glm::mat4> posed(static_cast<std::size_t>(rig.skeleton.joint_count()));
  PoseJob job{&rig.skeleton, rig.joint_axes, &s, posed, {}};
  EXPECT_TRUE(job.Validate().ok());
  job.Run();
  return posed;
}

// Linear blend skinning of the rest mesh with the rig's weights: enough to see that two poses
// give the same mesh (the pipeline's DQS is a function of the same skin transforms).
std::vector<glm::vec3> Mesh(const Rig& rig, const JointSample& s) {
  const auto posed = Posed(rig, s);
  std::vector<glm::vec3> out;
  const SkinWeights& w = *rig.artist_weights;
  for (std::size_t v = 0; v < rig.mesh.positions_m.size(); ++v) {
    glm::vec3 p(0.0f);
    for (int k = 0; k < kMaxInfluences; ++k) {
      const std::size_t i = v * kMaxInfluences + static_cast<std::size_t>(k);
      const auto j = w.joints[i];
      p += w.weights[i] * glm::vec3(posed[j] * rig.skeleton.inverse_bind[j] *
                                    glm::vec4(rig.mesh.positions_m[v], 1.0f));
    }
    out.push_back(p);
  }
  return out;
}

JointSample RandomSample(const Rig& rig, std::mt19937& rng) {
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  const int wrist = rig.skeleton.Find("wrist");
  for (int j = 0; j < rig.skeleton.joint_count(); ++j) {
    if (j == wrist) continue;  // the wrist's pose is the root motion
    const JointLimitsDeg& l = rig.limits[static_cast<std::size_t>(j)];
    for (int k = 0; k < 3; ++k) {
      // Abduction and twist within +-80 degrees: beyond, another angle triple gives the same
      // rotation (the tips have no limits), and the converter rightly prefers the smaller one.
      const float lo = k == 0 ? l.min[k] : std::max(l.min[k], -80.0f),
                  hi = k == 0 ? l.max[k] : std::min(l.max[k], 80.0f);
      std::uniform_real_distribution<float> d(lo, hi);
      s.angles_rad[static_cast<std::size_t>(j)][k] = glm::radians(d(rng));
    }
  }
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  s.root_position_m = {0.1f * u(rng), 0.1f * u(rng) + 1.2f, 0.1f * u(rng) - 0.3f};
  s.root_rotation = glm::normalize(glm::quat(u(rng), u(rng), u(rng), u(rng)));
  return s;
}

TEST(JointPoses, FkPosesConvertBackToTheSameAnglesAndMesh) {
  const Rig* rig = WebXrRig();
  HANDCAST_REQUIRE_ASSET(rig, "WebXR hand not installed (scripts/setup.sh)");
  ASSERT_TRUE(rig->artist_weights.has_value());
  auto conv = JointPoseConverter::Create(*rig);
  ASSERT_TRUE(conv.ok()) << conv.status().ToString();
  std::mt19937 rng(7);
  double worst_angle = 0.0, worst_mesh = 0.0, worst_joint = 0.0;
  int compared_angles = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const JointSample truth = RandomSample(*rig, rng);
    auto poses = WebXrJointPosesOf(*rig, truth);
    ASSERT_TRUE(poses.ok());
    ASSERT_EQ(poses->size(), 25u);
    JointSample back;
    int clamped = 0;
    ASSERT_TRUE(conv->Convert(*poses, &back, &clamped).ok());
    EXPECT_EQ(clamped, 0);
    for (std::size_t j = 0; j < truth.angles_rad.size(); ++j) {
      // Near +-90 degrees of flexion abduction and twist share an axis: only the rotation counts.
      if (std::fabs(std::cos(truth.angles_rad[j].x)) < 0.1f) continue;
      for (int k = 0; k < 3; ++k)
        worst_angle = std::max(worst_angle, static_cast<double>(std::fabs(back.angles_rad[j][k] -
                                                                          truth.angles_rad[j][k])));
      ++compared_angles;
    }
    const auto a = Posed(*rig, truth), b = Posed(*rig, back);
    for (std::size_t j = 0; j < a.size(); ++j)
      for (int c = 0; c < 4; ++c)
        worst_joint = std::max(worst_joint, static_cast<double>(glm::length(a[j][c] - b[j][c])));
    const auto ma = Mesh(*rig, truth), mb = Mesh(*rig, back);
    for (std::size_t v = 0; v < ma.size(); ++v)
      worst_mesh = std::max(worst_mesh, static_cast<double>(glm::distance(ma[v], mb[v])));
  }
  EXPECT_GT(compared_angles, 3000);
  EXPECT_LT(worst_angle, 2e-5) << "radians";
  EXPECT_LT(worst_joint, 1e-5);
  EXPECT_LT(worst_mesh, 1e-5) << "metres";
  std::printf("joint poses round trip: worst angle %.2e rad, joint %.2e, vertex %.2e m\n",
              worst_angle, worst_joint, worst_mesh);
}

TEST(JointPoses, FlexionAtNinetyDegreesKeepsTheRotation) {
  const Rig* rig = WebXrRig();
  HANDCAST_REQUIRE_ASSET(rig, "WebXR hand not installed (scripts/setup.sh)");
  auto conv = JointPoseConverter::Create(*rig);
  ASSERT_TRUE(conv.ok());
  JointSample truth = JointSample::Bind(rig->skeleton.joint_count());
  const auto pip =
      static_cast<std::size_t>(rig->skeleton.Find("index-finger-phalanx-intermediate"));
  const auto mcp = static_cast<std::size_t>(rig->skeleton.Find("middle-finger-phalanx-proximal"));
  truth.angles_rad[pip] = {glm::radians(90.0f), glm::radians(3.0f), glm::radians(-2.0f)};
  truth.angles_rad[mcp] = {glm::radians(93.0f), glm::radians(10.0f),
                           0.0f};  // past 90: the other Euler branch
  auto poses = WebXrJointPosesOf(*rig, truth);
  ASSERT_TRUE(poses.ok());
  JointSample back;
  ASSERT_TRUE(conv->Convert(*poses, &back).ok());
  EXPECT_NEAR(back.angles_rad[pip].x, truth.angles_rad[pip].x, 1e-4);
  EXPECT_NEAR(back.angles_rad[mcp].x, truth.angles_rad[mcp].x, 1e-4);
  EXPECT_NEAR(back.angles_rad[mcp].y, truth.angles_rad[mcp].y, 1e-4);
  const auto a = Posed(*rig, truth), b = Posed(*rig, back);
  for (std::size_t j = 0; j < a.size(); ++j)
    for (int c = 0; c < 4; ++c)
      EXPECT_LT(glm::length(a[j][c] - b[j][c]), 2e-5f) << rig->skeleton.names[j];
}

TEST(JointPoses, OutOfRangeIsClampedAndCounted) {
  const Rig* rig = WebXrRig();
  HANDCAST_REQUIRE_ASSET(rig, "WebXR hand not installed (scripts/setup.sh)");
  // Orientations alone (the bent DIP's child keeps its place: retargeting by positions would
  // straighten the bone again; the test below bends both).
  JointPoseChecks orientations_only;
  orientations_only.bone_directions_from_positions = false;
  auto conv = JointPoseConverter::Create(*rig, orientations_only);
  ASSERT_TRUE(conv.ok());
  // A DIP bent sideways by 30 degrees (its abduction range is +-10) is clamped to 10.
  const auto dip = static_cast<std::size_t>(rig->skeleton.Find("ring-finger-phalanx-distal"));
  ASSERT_LT(rig->limits[dip].max.y, 30.0f) << "the input must exceed the rig's limit";
  JointSample wide = JointSample::Bind(rig->skeleton.joint_count());
  auto poses = WebXrJointPosesOf(*rig, wide);
  ASSERT_TRUE(poses.ok());
  const glm::quat extra = glm::angleAxis(glm::radians(30.0f), glm::vec3(0, 1, 0));
  for (auto& p : *poses)
    if (p.index == 18) p.orientation = p.orientation * extra;  // ring-finger-phalanx-distal
  JointSample back;
  int clamped = 0;
  ASSERT_TRUE(conv->Convert(*poses, &back, &clamped).ok());
  EXPECT_GE(clamped, 1);
  EXPECT_NEAR(glm::degrees(back.angles_rad[dip].y), rig->limits[dip].max.y, 1e-3f);
  EXPECT_NEAR(glm::degrees(back.angles_rad[dip].y), 10.0f, 1e-3f);
}

// The same DIP bent sideways by 30 degrees, positions and orientations alike (as a headset reports
// it), retargeted by positions: clamped to its limit (10 degrees) and counted.
TEST(JointPoses, OutOfRangeBonesAreClampedAndCountedWithPositions) {
  const Rig* rig = WebXrRig();
  HANDCAST_REQUIRE_ASSET(rig, "WebXR hand not installed (scripts/setup.sh)");
  auto conv = JointPoseConverter::Create(*rig);
  ASSERT_TRUE(conv.ok());
  const auto dip = static_cast<std::size_t>(rig->skeleton.Find("ring-finger-phalanx-distal"));
  ASSERT_LT(rig->limits[dip].max.y, 30.0f) << "the input must exceed the rig's limit";
  JointSample wide = JointSample::Bind(rig->skeleton.joint_count());
  wide.angles_rad[dip].y = glm::radians(30.0f);
  auto poses = WebXrJointPosesOf(*rig, wide);
  ASSERT_TRUE(poses.ok());
  JointSample back;
  int clamped = 0;
  ASSERT_TRUE(conv->Convert(*poses, &back, &clamped).ok());
  EXPECT_GE(clamped, 1);
  EXPECT_NEAR(glm::degrees(back.angles_rad[dip].y), rig->limits[dip].max.y, 1e-3f);
  EXPECT_NEAR(glm::degrees(back.angles_rad[dip].y), 10.0f, 1e-3f);
}

TEST(JointPoses, BadInputNamesTheField) {
  const Rig* rig = WebXrRig();
  HANDCAST_REQUIRE_ASSET(rig, "WebXR hand not installed (scripts/setup.sh)");
  auto conv = JointPoseConverter::Create(*rig);
  ASSERT_TRUE(conv.ok());
  auto good = WebXrJointPosesOf(*rig, JointSample::Bind(rig->skeleton.joint_count()));
  ASSERT_TRUE(good.ok());
  auto refuse = [&](std::vector<JointPoseInput> poses, const std::string& expected) {
    JointSample out;
    const Status st = conv->Convert(poses, &out);
    EXPECT_FALSE(st.ok()) << expected;
    EXPECT_NE(st.message().find(expected), std::string::npos) << st.message();
  };
  {
    auto p = *good;
    p[3].orientation = glm::quat(0.5f, 0.0f, 0.0f, 0.0f);
    refuse(p, "joints[3].orientation: not a unit quaternion");
  }
  {
    auto p = *good;
    p[4].position_m.y = std::nanf("");
    refuse(p, "joints[4].position_m: expected finite numbers");
  }
  {
    auto p = *good;
    p[5].orientation.w = std::numeric_limits<float>::infinity();
    refuse(p, "joints[5].orientation: expected finite numbers");
  }
  {
    auto p = *good;
    p[6].index = 40;
    refuse(p, "joints[6].index: 40, WebXR hands have 25 joints");
  }
  {
    auto p = *good;
    p[7].index = 2;
    refuse(p, "joints[7].index: 2 (thumb-phalanx-proximal) appears twice");
  }
  {
    auto p = *good;
    p.erase(p.begin());
    refuse(p, "the wrist (index 0) is required");
  }
}

TEST(JointPoses, AnglesFromDeltaInvertsJointDelta) {
  const JointAxes axes;  // the WebXR axes: flex -X, abduction +Y, twist -Z (a left-handed triple)
  JointLimitsDeg lim;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> d(-80.0f, 80.0f);
  for (int i = 0; i < 200; ++i) {
    const glm::vec3 a(glm::radians(d(rng)), glm::radians(d(rng)), glm::radians(d(rng)));
    const glm::vec3 back = AnglesFromDelta(axes, glm::dquat(JointDelta(axes, a)), lim);
    EXPECT_LT(glm::length(back - a), 1e-4f) << a.x << " " << a.y << " " << a.z;
  }
}

}  // namespace
}  // namespace handcast
