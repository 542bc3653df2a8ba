// A left hand for a right rig (issue 13): the other side's Leap hand or joint poses are refused
// with both hands named, unless `mirror` asks to mirror them across the device's (the
// publisher's) x = 0 plane. A hand mirrored to the other side and mirrored back by the converter
// gives the samples of the hand itself; npm iwer's left poses mirrored give the right poses'.
#include <gtest/gtest.h>

#include <glm/geometric.hpp>
#include <string>
#include <vector>

#include "pose/joint_poses.h"
#include "rig/rig_config.h"
#include "source/leap_to_angles.h"
#include "support/assets.h"
#include "support/iwer_hand_poses.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

const Rig* RightRig() {
  static const StatusOr<LoadedRig> rig = LoadRig(test::RigPath("webxr-right.json"));
  return rig.ok() ? &rig->rig : nullptr;
}

glm::vec3 Mirrored(const glm::vec3& v) { return {-v.x, v.y, v.z}; }

// A Leap hand as its mirror image across the device's x = 0 plane, of the other type (Leap's
// bases mirrored too: a right hand's right-handed bases become a left hand's left-handed ones).
LeapHand MirroredHand(LeapHand h) {
  h.type = h.type == LeapHandType::kRight ? LeapHandType::kLeft : LeapHandType::kRight;
  h.palm_position_m = Mirrored(h.palm_position_m);
  h.palm_normal = Mirrored(h.palm_normal);
  h.direction = Mirrored(h.direction);
  if (h.wrist_m) h.wrist_m = Mirrored(*h.wrist_m);
  for (LeapFinger& f : h.fingers) {
    for (glm::vec3& p : f.joints_m) p = Mirrored(p);
    for (glm::mat3& b : f.bases)
      for (int c = 0; c < 3; ++c) b[c] = Mirrored(b[c]);
  }
  return h;
}

void ExpectSameSamples(const JointSample& a, const JointSample& b, double tolerance_rad) {
  ASSERT_EQ(a.angles_rad.size(), b.angles_rad.size());
  double worst = 0.0;
  for (std::size_t j = 0; j < a.angles_rad.size(); ++j)
    worst = std::max(worst, static_cast<double>(glm::length(a.angles_rad[j] - b.angles_rad[j])));
  EXPECT_LT(worst, tolerance_rad);
  EXPECT_LT(glm::distance(a.root_position_m, b.root_position_m), 1e-5f);
  EXPECT_GT(std::fabs(glm::dot(a.root_rotation, b.root_rotation)), 1.0f - 1e-5f);
}

TEST(Mirror, TheOtherLeapHandIsRefusedNamingBothHands) {
  HANDCAST_REQUIRE_ASSET(RightRig(), "WebXR hand not installed (scripts/setup.sh)");
  LeapConversionOptions left;
  left.hand = LeapHandType::kLeft;
  auto refused = LeapToAngles::Create(*RightRig(), left);
  ASSERT_FALSE(refused.ok());
  const std::string& m = refused.status().message();
  EXPECT_NE(m.find("left"), std::string::npos) << m;
  EXPECT_NE(m.find("right"), std::string::npos) << m;
  EXPECT_NE(m.find("mirror"), std::string::npos) << m;
  // Mirroring the rig's own side would make a left-looking hand of it: refused too.
  LeapConversionOptions own;
  own.hand = LeapHandType::kRight;
  own.mirror = true;
  auto pointless = LeapToAngles::Create(*RightRig(), own);
  ASSERT_FALSE(pointless.ok());
  EXPECT_NE(pointless.status().message().find("mirror"), std::string::npos)
      << pointless.status().message();
  // The rig's own side, chosen or by default, is taken as it is.
  own.mirror = false;
  EXPECT_TRUE(LeapToAngles::Create(*RightRig(), own).ok());
}

TEST(Mirror, AMirroredLeapRecordingMirroredBackGivesTheSameSamples) {
  HANDCAST_REQUIRE_ASSET(RightRig(), "WebXR hand not installed (scripts/setup.sh)");
  HANDCAST_REQUIRE_ASSET(test::FingerTapPath(), "finger-tap not installed (scripts/setup.sh)");
  auto rec = LoadLeapRecording(test::FingerTapPath());
  ASSERT_TRUE(rec.ok());
  auto direct = LeapToAngles::Create(*RightRig());
  LeapConversionOptions options;
  options.mirror = true;  // the other hand: the left one
  auto mirrored = LeapToAngles::Create(*RightRig(), options);
  ASSERT_TRUE(direct.ok() && mirrored.ok()) << mirrored.status().ToString();
  EXPECT_EQ(mirrored->hand_type(), LeapHandType::kLeft);
  LeapRecording left = *rec;
  for (LeapFrame& f : left.frames)
    for (LeapHand& h : f.hands) h = MirroredHand(h);
  auto want = ConvertLeapFrames(*rec, *direct);
  auto got = ConvertLeapFrames(left, *mirrored);
  ASSERT_TRUE(want.ok() && got.ok()) << got.status().ToString();
  ASSERT_EQ(got->size(), want->size());
  for (std::size_t i = 0; i < got->size(); ++i) {
    SCOPED_TRACE(i);
    ExpectSameSamples((*got)[i], (*want)[i], 1e-5);
  }
  // The mirrored converter reads left hands only; a right one is refused naming both.
  const LeapHand& right = rec->frames[0].hands[0];
  auto wrong = mirrored->Convert(right, 0.0);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("a right hand"), std::string::npos)
      << wrong.status().message();
}

std::vector<JointPoseInput> MirroredPoses(std::vector<JointPoseInput> poses) {
  for (JointPoseInput& p : poses) {
    p.position_m = Mirrored(p.position_m);
    p.orientation = glm::quat(p.orientation.w, p.orientation.x, -p.orientation.y,
                              -p.orientation.z);  // S R S, S = diag(-1, 1, 1)
  }
  return poses;
}

TEST(Mirror, JointPosesOfTheOtherHandAreMirroredOnRequest) {
  HANDCAST_REQUIRE_ASSET(RightRig(), "WebXR hand not installed (scripts/setup.sh)");
  HANDCAST_REQUIRE_ASSET(test::IwerHandPosePath("pinch"),
                         "npm iwer not installed (scripts/setup.sh)");
  const Rig& rig = *RightRig();
  auto plain = JointPoseConverter::Create(rig);
  JointPoseChecks checks;
  checks.mirror = true;
  auto mirror = JointPoseConverter::Create(rig, checks);
  ASSERT_TRUE(plain.ok() && mirror.ok());
  for (const char* name : test::kIwerPoseNames) {
    SCOPED_TRACE(name);
    // npm iwer's recorded left hand, placed in a room, mirrored by the converter, drives the right
    // rig as iwer's own right hand (the same pose mirrored by iwer) does.
    auto left = test::IwerHandPose(name, false), right = test::IwerHandPose(name, true);
    ASSERT_TRUE(left && right);
    JointSample refused, want, got;
    const Status st = plain->Convert(*left, &refused);
    ASSERT_FALSE(st.ok());
    EXPECT_NE(st.message().find("a left hand"), std::string::npos) << st.message();
    EXPECT_NE(st.message().find("is a right hand"), std::string::npos) << st.message();
    ASSERT_TRUE(plain->Convert(*right, &want).ok());
    const Status m = mirror->Convert(*left, &got);
    ASSERT_TRUE(m.ok()) << m.ToString();
    ExpectSameSamples(got, want, 1e-4);
    // A right pose mirrored to a left one and mirrored back: the same sample.
    const auto placed =
        test::Placed(*right, {0.4f, 1.3f, -0.5f}, glm::angleAxis(0.8f, glm::vec3(0, 1, 0)));
    JointSample a, b;
    ASSERT_TRUE(plain->Convert(placed, &a).ok());
    ASSERT_TRUE(mirror->Convert(MirroredPoses(placed), &b).ok());
    ExpectSameSamples(b, a, 1e-5);
    // Mirroring a right hand for a right rig makes a left one: refused.
    EXPECT_FALSE(mirror->Convert(placed, &b).ok());
  }
}

}  // namespace
}  // namespace handcast
