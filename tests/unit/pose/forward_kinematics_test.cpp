#include "pose/forward_kinematics.h"

#include <gtest/gtest.h>

#include "rig/builtin_finger.h"
#include "rig/rig_config.h"
#include "support/assets.h"

namespace handcast {
namespace {

std::vector<glm::mat4> PosedWorld(const Rig& rig, const JointSample& s,
                                  std::vector<glm::mat4>* skin_out = nullptr) {
  std::vector<glm::mat4> posed(static_cast<std::size_t>(rig.skeleton.joint_count())),
      skin(posed.size());
  PoseJob job{&rig.skeleton, rig.joint_axes, &s, posed, skin};
  EXPECT_TRUE(job.Validate().ok());
  job.Run();
  if (skin_out) *skin_out = skin;
  return posed;
}

TEST(ForwardKinematics, BindPoseGivesIdentitySkinExactly) {
  const Rig rig = MakeBuiltinFinger();
  std::vector<glm::mat4> skin;
  const auto posed = PosedWorld(rig, JointSample::Bind(rig.skeleton.joint_count()), &skin);
  for (std::size_t j = 0; j < skin.size(); ++j) {
    EXPECT_EQ(skin[j], glm::mat4(1.0f)) << rig.skeleton.names[j];
    EXPECT_EQ(posed[j], rig.skeleton.bind_world[j]);
  }
}

TEST(ForwardKinematics, PositiveFlexionBendsTowardThePalm) {
  const Rig rig = MakeBuiltinFinger();  // palm side is -Y
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  const int pip = rig.skeleton.Find("index-finger-phalanx-intermediate");
  const int tip = rig.skeleton.Find("index-finger-tip");
  s.angles_rad[static_cast<std::size_t>(pip)] = {glm::radians(90.0f), 0, 0};
  const auto posed = PosedWorld(rig, s);
  // PIP at z=-0.045; the 45 mm of finger beyond it now points straight down (-Y).
  const glm::vec3 t(posed[static_cast<std::size_t>(tip)][3]);
  EXPECT_NEAR(t.x, 0.0f, 1e-6f);
  EXPECT_NEAR(t.y, -0.045f, 1e-6f);
  EXPECT_NEAR(t.z, -0.045f, 1e-6f);
  // The joint itself does not move; its children rotate with it.
  EXPECT_NEAR(
      glm::distance(glm::vec3(posed[static_cast<std::size_t>(pip)][3]), glm::vec3(0, 0, -0.045f)),
      0.0f, 1e-7f);
  const glm::vec3 bone_dir = -glm::vec3(posed[static_cast<std::size_t>(tip)][2]);  // local -Z
  EXPECT_NEAR(bone_dir.y, -1.0f, 1e-6f);
}

TEST(ForwardKinematics, AnglesComposeAlongTheChain) {
  const Rig rig = MakeBuiltinFinger();
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  for (const char* name : {"index-finger-phalanx-proximal", "index-finger-phalanx-intermediate"})
    s.angles_rad[static_cast<std::size_t>(rig.skeleton.Find(name))] = {glm::radians(45.0f), 0, 0};
  const auto posed = PosedWorld(rig, s);
  const glm::vec3 dir = -glm::vec3(
      posed[static_cast<std::size_t>(rig.skeleton.Find("index-finger-phalanx-distal"))][2]);
  EXPECT_NEAR(dir.y, -1.0f, 1e-6f);  // 45 + 45 = 90 degrees
}

TEST(ForwardKinematics, AbductionAndTwistTurnAboutTheirAxes) {
  const Rig rig = MakeBuiltinFinger();
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  const auto mcp = static_cast<std::size_t>(rig.skeleton.Find("index-finger-phalanx-proximal"));
  s.angles_rad[mcp] = {0, glm::radians(90.0f), 0};  // about +Y: -Z turns to -X
  auto posed = PosedWorld(rig, s);
  EXPECT_NEAR(-posed[mcp][2].x, -1.0f, 1e-6f);
  s.angles_rad[mcp] = {0, 0, glm::radians(90.0f)};  // about the bone: back of finger +Y turns to +X
  posed = PosedWorld(rig, s);
  EXPECT_NEAR(glm::distance(glm::vec3(posed[mcp][1]), glm::vec3(1, 0, 0)), 0.0f, 1e-6f);
}

TEST(ForwardKinematics, RootMotionMovesTheWholeRig) {
  const Rig rig = MakeBuiltinFinger();
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  s.root_position_m = {0.1f, 0.2f, 0.3f};
  s.root_rotation = glm::angleAxis(glm::radians(90.0f), glm::vec3(0, 1, 0));
  std::vector<glm::mat4> skin;
  PosedWorld(rig, s, &skin);
  const glm::mat4 expected = RigidTransform(s.root_rotation, s.root_position_m);
  for (const auto& m : skin)
    for (int c = 0; c < 4; ++c) EXPECT_NEAR(glm::distance(m[c], expected[c]), 0.0f, 1e-6f);
}

TEST(ForwardKinematics, WebXrFlexionCurlsTheIndexTowardThePalm) {
  auto loaded = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
  HANDCAST_REQUIRE_ASSET(loaded.ok(), loaded.status().ToString() << " (run scripts/setup.sh)");
  const Rig& rig = loaded->rig;
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  const auto mcp = static_cast<std::size_t>(rig.skeleton.Find("index-finger-phalanx-proximal"));
  const auto tip = static_cast<std::size_t>(rig.skeleton.Find("index-finger-tip"));
  s.angles_rad[mcp] = {glm::radians(80.0f), 0, 0};
  const auto posed = PosedWorld(rig, s);
  // The palm faces along the MCP joint's bind-pose -Y; the tip moves that way.
  const glm::vec3 palm = -glm::vec3(rig.skeleton.bind_world[mcp][1]);
  const glm::vec3 moved = glm::vec3(posed[tip][3]) - glm::vec3(rig.skeleton.bind_world[tip][3]);
  EXPECT_GT(glm::dot(moved, palm), 0.02f);  // tens of millimetres toward the palm
  // And the thumb tip lies on the palm side of the index knuckle in the rest pose.
  const auto thumb_tip = static_cast<std::size_t>(rig.skeleton.Find("thumb-tip"));
  EXPECT_GT(glm::dot(glm::vec3(rig.skeleton.bind_world[thumb_tip][3]) -
                         glm::vec3(rig.skeleton.bind_world[mcp][3]),
                     palm),
            0.0f);
}

}  // namespace
}  // namespace handcast
