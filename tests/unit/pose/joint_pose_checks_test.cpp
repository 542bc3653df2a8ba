// The semantic checks on joint poses (issue 15): poses composed with the rigs' own forward
// kinematics (both hands, several gestures, room-scale places) are accepted; each wrong input a
// real headset stream can carry is refused with what is wrong.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <glm/geometric.hpp>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "pose/joint_poses.h"
#include "rig/rig_config.h"
#include "support/assets.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

const Rig* RigOf(const std::string& file) {
  static const StatusOr<LoadedRig> right = LoadRig(test::RigPath("webxr-right.json"));
  static const StatusOr<LoadedRig> left = LoadRig(test::RigPath("webxr-left.json"));
  const auto& r = file == "right" ? right : left;
  return r.ok() ? &r->rig : nullptr;
}

// Gestures by flexion per finger joint (degrees): flat, relaxed, fist, point, pinch-ish.
JointSample Gesture(const Rig& rig, int gesture, const glm::vec3& at, float turn) {
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  const float flex[5] = {0.0f, 15.0f, 75.0f, 40.0f, 30.0f};
  for (int j = 0; j < rig.skeleton.joint_count(); ++j) {
    const std::string& name = rig.skeleton.names[static_cast<std::size_t>(j)];
    if (name == "wrist" || name.find("metacarpal") != std::string::npos) continue;
    float f = flex[gesture];
    if (gesture == 3 && name.find("index") != std::string::npos) f = 0.0f;  // point
    const JointLimitsDeg& l = rig.limits[static_cast<std::size_t>(j)];
    s.angles_rad[static_cast<std::size_t>(j)].x = glm::radians(std::clamp(f, l.min.x, l.max.x));
  }
  s.root_position_m = at;
  s.root_rotation = glm::angleAxis(turn, glm::normalize(glm::vec3(0.2f, 1.0f, -0.3f)));
  return s;
}

const glm::vec3 kPlaces[] = {{0.15f, 1.25f, -0.35f}, {2.0f, 1.5f, -3.0f}, {-9.0f, 0.8f, 9.5f}};

class Checks : public ::testing::TestWithParam<const char*> {
 protected:
  void SetUp() override {
    rig_ = RigOf(GetParam());
    other_ = RigOf(std::string(GetParam()) == "right" ? "left" : "right");
    HANDCAST_REQUIRE_ASSET(rig_ && other_, "WebXR hand not installed (scripts/setup.sh)");
    auto conv = JointPoseConverter::Create(*rig_);
    ASSERT_TRUE(conv.ok()) << conv.status().ToString();
    conv_.emplace(std::move(conv).value());
  }
  std::vector<JointPoseInput> Poses(const Rig& rig, int gesture, int place) {
    auto p = WebXrJointPosesOf(rig, Gesture(rig, gesture, kPlaces[place], 0.5f + place));
    EXPECT_TRUE(p.ok());
    return p.ok() ? *p : std::vector<JointPoseInput>{};
  }
  void Refused(const std::vector<JointPoseInput>& p, const std::string& expected) {
    JointSample out;
    const Status st = conv_->Convert(p, &out);
    ASSERT_FALSE(st.ok()) << "accepted; expected: " << expected;
    EXPECT_NE(st.message().find(expected), std::string::npos) << st.message();
    std::printf("  %s: %s\n", GetParam(), st.message().c_str());
  }
  const Rig* rig_ = nullptr;
  const Rig* other_ = nullptr;
  std::optional<JointPoseConverter> conv_;
};

TEST_P(Checks, TheRigsOwnPosesAreAcceptedAnywhere) {
  for (int g = 0; g < 5; ++g)
    for (int place = 0; place < 3; ++place) {
      JointSample out;
      const Status st = conv_->Convert(Poses(*rig_, g, place), &out);
      EXPECT_TRUE(st.ok()) << "gesture " << g << " place " << place << ": " << st.ToString();
    }
}

TEST_P(Checks, TheOtherHandIsRefused) {
  const std::string other = std::string(GetParam()) == "right" ? "left" : "right";
  for (int g = 0; g < 5; ++g)
    Refused(Poses(*other_, g, g % 3), "a " + other + " hand (the thumb's side of the palm");
}

TEST_P(Checks, JointsReversedShuffledOrRenumberedAreRefused) {
  for (int g : {0, 2}) {
    auto reversed = Poses(*rig_, g, 1);
    for (auto& j : reversed) j.index = j.index == 0 ? 0 : 25 - j.index;  // wrist kept
    Refused(reversed, "joint order or identity wrong");
    auto all_reversed = Poses(*rig_, g, 1);
    for (auto& j : all_reversed) j.index = 24 - j.index;
    Refused(all_reversed, "joint order or identity wrong");
    auto shuffled = Poses(*rig_, g, 2);
    std::mt19937 rng(15);
    std::vector<int> perm(24);
    for (int i = 0; i < 24; ++i) perm[static_cast<std::size_t>(i)] = i + 1;
    std::shuffle(perm.begin(), perm.end(), rng);
    for (auto& j : shuffled)
      if (j.index > 0) j.index = perm[static_cast<std::size_t>(j.index - 1)];
    Refused(shuffled, "joint order or identity wrong");
    // 24 joints numbered 0..23 (one left out, the rest shifted down).
    auto renumbered = Poses(*rig_, g, 0);
    renumbered.erase(renumbered.begin() + 4);  // thumb-tip
    for (auto& j : renumbered)
      if (j.index > 4) --j.index;
    Refused(renumbered, "joint order or identity wrong");
  }
}

TEST_P(Checks, FramesWithYTowardThePalmOrBonesNotAlongMinusZAreRefused) {
  const glm::quat about_z = glm::angleAxis(glm::radians(180.0f), glm::vec3(0, 0, 1));
  const glm::quat about_x = glm::angleAxis(glm::radians(180.0f), glm::vec3(1, 0, 0));
  for (int g = 0; g < 5; ++g) {
    auto flipped = Poses(*rig_, g, 1);
    for (auto& j : flipped) j.orientation = j.orientation * about_z;
    Refused(flipped, "+Y axis faces the palm");
    auto reversed = Poses(*rig_, g, 2);
    for (auto& j : reversed) j.orientation = j.orientation * about_x;
    Refused(reversed, "-Z axis is");
  }
}

TEST_P(Checks, PositionsBeyondTheBoundAreRefused) {
  auto far = Poses(*rig_, 1, 0);
  far[0].position_m = {1e30f, 1.0f, 0.0f};
  Refused(far, "joints[0].position_m: (");
  Refused(far, "beyond the stream's bound of +-10");
  auto p = Poses(*rig_, 1, 0);
  for (auto& j : p) j.position_m += glm::vec3(0.0f, 0.0f, -10.5f);
  Refused(p, "beyond the stream's bound");
  // With a bigger bound the same hand is fine.
  JointPoseChecks wide;
  wide.bound_m = 100.0f;
  auto conv = JointPoseConverter::Create(*rig_, wide);
  ASSERT_TRUE(conv.ok());
  JointSample out;
  EXPECT_TRUE(conv->Convert(p, &out).ok());
  // Millimetres instead of metres: the hand's size says so.
  auto mm = Poses(*rig_, 1, 0);
  for (auto& j : mm) j.position_m = (j.position_m - mm[0].position_m) * 1000.0f * 0.001f * 5.0f;
  Refused(mm, "times the rig's (expected 0.5..2)");
}

INSTANTIATE_TEST_SUITE_P(BothHands, Checks, ::testing::Values("right", "left"),
                         [](const auto& p) { return std::string(p.param); });

}  // namespace
}  // namespace handcast
