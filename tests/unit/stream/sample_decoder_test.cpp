// PUBLISH_SAMPLE bodies to samples: Leap v6 frames converted as a recording is, joint poses,
// the binary angles, and bad input refused naming the field.
#include <gtest/gtest.h>

#include <cmath>

#include "rig/builtin_finger.h"
#include "rig/rig_config.h"
#include "source/leap_recording.h"
#include "stream/sample_source.h"
#include "support/assets.h"
#include "support/iwer_hand_poses.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

const Rig* WebXr(const char* file) {
  static std::map<std::string, StatusOr<LoadedRig>> cache;
  auto it = cache.find(file);
  if (it == cache.end()) it = cache.emplace(file, LoadRig(test::RigPath(file))).first;
  return it->second.ok() ? &it->second->rig : nullptr;
}

TEST(SampleDecoder, LeapFramesGiveTheSamplesOfTheRecordingsConversion) {
  const Rig* rig = WebXr("webxr-right.json");
  HANDCAST_REQUIRE_ASSET(rig && std::filesystem::exists(test::FingerTapPath()),
                         "run scripts/setup.sh");
  auto frames = LoadLeapFrameObjects(test::FingerTapPath());
  ASSERT_TRUE(frames.ok()) << frames.status().ToString();
  ASSERT_EQ(frames->objects.size(), frames->recording.frames.size());
  auto converter = LeapToAngles::Create(*rig);
  ASSERT_TRUE(converter.ok());
  const SampleDecoder decoder(*rig);
  EXPECT_NE(decoder.capabilities() & protocol::kCapSamplesLeap, 0u);
  int with_hand = 0;
  for (std::size_t i = 0; i < frames->objects.size(); ++i) {
    JointSample got;
    auto r = decoder.Decode(protocol::SampleLeap{frames->objects[i].dump()}, &got);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    const LeapHand* hand = frames->recording.frames[i].FindHand(LeapHandType::kRight);
    ASSERT_EQ(r->has_sample, hand != nullptr);
    if (!hand) continue;
    ++with_hand;
    auto want = converter->Convert(*hand, 0.0);
    ASSERT_TRUE(want.ok());
    ASSERT_EQ(got.angles_rad.size(), want->angles_rad.size());
    // The text round trip (JSON doubles of the file's millimetres) keeps every number exactly.
    for (std::size_t j = 0; j < got.angles_rad.size(); ++j)
      EXPECT_EQ(got.angles_rad[j], want->angles_rad[j]) << i << " " << j;
    EXPECT_EQ(got.root_position_m, want->root_position_m);
    EXPECT_EQ(got.root_rotation, want->root_rotation);
  }
  EXPECT_GT(with_hand, 50);
}

TEST(SampleDecoder, LeapFrameTakesTheHandOfTheRigsSide) {
  const Rig* left = WebXr("webxr-left.json");
  const Rig* right = WebXr("webxr-right.json");
  HANDCAST_REQUIRE_ASSET(left && right, "run scripts/setup.sh");
  const std::string path = test::SharedRecording("three-claps.json.lz");
  HANDCAST_OPTIONAL_SHARED_DATA(path, "no " << path);
  auto frames = LoadLeapFrameObjects(path);
  ASSERT_TRUE(frames.ok()) << frames.status().ToString();
  const SampleDecoder l(*left), r(*right);
  auto lconv = LeapToAngles::Create(*left);
  ASSERT_TRUE(lconv.ok());
  int both = 0;
  for (std::size_t i = 0; i < frames->objects.size(); ++i) {
    const LeapFrame& f = frames->recording.frames[i];
    if (!f.FindHand(LeapHandType::kLeft) || !f.FindHand(LeapHandType::kRight)) continue;
    ++both;
    JointSample a, b;
    ASSERT_TRUE(l.Decode(protocol::SampleLeap{frames->objects[i].dump()}, &a).ok());
    ASSERT_TRUE(r.Decode(protocol::SampleLeap{frames->objects[i].dump()}, &b).ok());
    auto want = lconv->Convert(*f.FindHand(LeapHandType::kLeft), 0.0);
    ASSERT_TRUE(want.ok());
    EXPECT_EQ(a.root_position_m, want->root_position_m);
    EXPECT_NE(a.root_position_m, b.root_position_m);  // two hands, two places
  }
  EXPECT_GT(both, 10);
}

// "mirror" (a left hand for a right rig): the decoder reads the other side's hand, mirrored as
// LeapToAngles mirrors it; frames with only the rig's own side give no sample.
TEST(SampleDecoder, MirroredLeapFramesTakeTheOtherHand) {
  const Rig* right = WebXr("webxr-right.json");
  HANDCAST_REQUIRE_ASSET(right && std::filesystem::exists(test::FingerTapPath()),
                         "run scripts/setup.sh");
  LeapConversionOptions mirror;
  mirror.mirror = true;
  const SampleDecoder decoder(*right, {}, {}, mirror);
  EXPECT_NE(decoder.capabilities() & protocol::kCapSamplesLeap, 0u);
  auto tap = LoadLeapFrameObjects(test::FingerTapPath());  // right hands only
  ASSERT_TRUE(tap.ok());
  for (const auto& object : tap->objects) {
    JointSample s;
    auto r = decoder.Decode(protocol::SampleLeap{object.dump()}, &s);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_FALSE(r->has_sample);
  }
  const std::string path = test::SharedRecording("three-claps.json.lz");
  HANDCAST_OPTIONAL_SHARED_DATA(path, "no " << path);
  auto frames = LoadLeapFrameObjects(path);
  ASSERT_TRUE(frames.ok()) << frames.status().ToString();
  auto conv = LeapToAngles::Create(*right, mirror);
  ASSERT_TRUE(conv.ok());
  int left = 0;
  for (std::size_t i = 0; i < frames->objects.size(); ++i) {
    const LeapHand* hand = frames->recording.frames[i].FindHand(LeapHandType::kLeft);
    if (!hand) continue;
    ++left;
    JointSample got;
    auto r = decoder.Decode(protocol::SampleLeap{frames->objects[i].dump()}, &got);
    ASSERT_TRUE(r.ok() && r->has_sample);
    auto want = conv->Convert(*hand, 0.0);
    ASSERT_TRUE(want.ok());
    for (std::size_t j = 0; j < got.angles_rad.size(); ++j)
      EXPECT_EQ(got.angles_rad[j], want->angles_rad[j]) << i << " " << j;
    EXPECT_EQ(got.root_position_m, want->root_position_m);
  }
  EXPECT_GT(left, 10);
}

TEST(SampleDecoder, BadLeapFramesNameTheField) {
  const Rig* rig = WebXr("webxr-right.json");
  HANDCAST_REQUIRE_ASSET(rig, "run scripts/setup.sh");
  const SampleDecoder decoder(*rig);
  JointSample s;
  auto refuse = [&](const std::string& text, const std::string& expected) {
    auto r = decoder.Decode(protocol::SampleLeap{text}, &s);
    ASSERT_FALSE(r.ok()) << text;
    EXPECT_NE(r.status().message().find(expected), std::string::npos) << r.status().message();
  };
  refuse("{\"id\": 1", "leap");
  refuse("[1, 2]", "leap: expected a frame object");
  refuse(R"({"id": 1, "hands": []})", "leap.timestamp: missing");
  refuse(
      R"({"id": 1, "timestamp": 5, "hands": [{"id": 3, "type": "right", "palmPosition": [0, "x", 0]}]})",
      "leap.hands[0].palmPosition");
  // A frame without the rig's hand is no sample and no error: the stream holds its pose.
  auto none = decoder.Decode(
      protocol::SampleLeap{R"({"id": 1, "timestamp": 5, "hands": [], "pointables": []})"}, &s);
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_sample);
  // The builtin finger has no WebXR hand: it takes no Leap frames and no joint poses.
  const Rig finger = MakeBuiltinFinger();
  const SampleDecoder fd(finger);
  EXPECT_EQ(fd.capabilities() & protocol::kCapSamplesLeap, 0u);
  auto r = fd.Decode(protocol::SampleLeap{R"({"timestamp": 1})"}, &s);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("cannot take Leap frames"), std::string::npos)
      << r.status().message();
}

TEST(SampleDecoder, JointPosesOfAPoseGiveThatPose) {
  const Rig* rig = WebXr("webxr-right.json");
  HANDCAST_REQUIRE_ASSET(rig, "run scripts/setup.sh");
  JointSample truth = JointSample::Bind(rig->skeleton.joint_count());
  truth.angles_rad[static_cast<std::size_t>(rig->skeleton.Find("index-finger-phalanx-proximal"))] =
      {0.7f, 0.1f, 0.05f};
  truth.root_position_m = {0.1f, 1.3f, -0.2f};
  truth.root_rotation = glm::normalize(glm::quat(0.9f, 0.1f, 0.3f, -0.2f));
  auto poses = WebXrJointPosesOf(*rig, truth);
  ASSERT_TRUE(poses.ok());
  protocol::SampleJointPoses body;
  for (const auto& p : *poses)
    body.joints.push_back({static_cast<std::uint16_t>(p.index),
                           {p.position_m.x, p.position_m.y, p.position_m.z},
                           {p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w}});
  const SampleDecoder decoder(*rig);
  JointSample got;
  auto r = decoder.Decode(body, &got);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  for (std::size_t j = 0; j < got.angles_rad.size(); ++j)
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(got.angles_rad[j][k], truth.angles_rad[j][k], 2e-5) << rig->skeleton.names[j];
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(got.root_position_m[k], truth.root_position_m[k], 1e-6);
  EXPECT_GT(std::fabs(glm::dot(got.root_rotation, truth.root_rotation)), 1.0f - 1e-6f);
  // Bad input names the field.
  auto refuse = [&](protocol::SampleJointPoses b, const std::string& expected) {
    auto bad = decoder.Decode(b, &got);
    ASSERT_FALSE(bad.ok()) << expected;
    EXPECT_NE(bad.status().message().find(expected), std::string::npos) << bad.status().message();
  };
  auto b = body;
  b.joints[2].orientation = {0.0f, 0.0f, 0.0f, 2.0f};
  refuse(b, "joints[2].orientation: not a unit quaternion");
  b = body;
  b.joints[1].position_m[2] = NAN;
  refuse(b, "joints[1].position_m");
  b = body;
  b.joints[3].index = 25;
  refuse(b, "joints[3].index: 25");
  b = body;
  b.joints[4].index = 0;
  refuse(b, "joints[4].index: 0 (wrist) appears twice");
}

TEST(SampleDecoder, AnglesAreCheckedAndClamped) {
  const Rig* webxr = WebXr("webxr-right.json");
  HANDCAST_REQUIRE_ASSET(webxr, "run scripts/setup.sh");
  const Rig& rig = *webxr;
  const auto pip =
      static_cast<std::uint16_t>(rig.skeleton.Find("index-finger-phalanx-intermediate"));
  const SampleDecoder decoder(rig);
  JointSample s;
  protocol::SampleAngles a;
  a.joints = {{pip, {3.0f, 0.0f, 0.0f}}};  // 172 degrees of flexion; the PIP stops at 110
  auto r = decoder.Decode(a, &s);
  ASSERT_TRUE(r.ok());
  EXPECT_GE(r->clamped, 1);
  EXPECT_NEAR(glm::degrees(s.angles_rad[pip].x), 110.0f, 1e-3f);
  a.joints = {{1, {0.1f, 0.0f, 0.0f}}, {1, {0.2f, 0.0f, 0.0f}}};
  auto dup = decoder.Decode(a, &s);
  ASSERT_FALSE(dup.ok());
  EXPECT_NE(dup.status().message().find("joints[1].index: 1"), std::string::npos)
      << dup.status().message();
  a.joints = {{200, {0.1f, 0.0f, 0.0f}}};
  auto unknown = decoder.Decode(a, &s);
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("joints[0].index: 200, the rig has"),
            std::string::npos);
  SampleParseOptions strict;
  strict.clamp_to_limits = false;
  const SampleDecoder refusing(rig, strict);
  a.joints = {{pip, {3.0f, 0.0f, 0.0f}}};
  auto out = refusing.Decode(a, &s);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("outside the rig's limits"), std::string::npos)
      << out.status().message();
}

// Issue 13: clamp_to_limits off refuses a Leap frame or joint-pose sample whose conversion clamps
// (finger-tap clamps in every frame; iwer's pointing hand 2 angles), as it refuses angles.
TEST(SampleDecoder, ClampToLimitsOffRefusesClampedLeapFramesAndJointPoses) {
  const Rig* rig = WebXr("webxr-right.json");
  HANDCAST_REQUIRE_ASSET(rig && std::filesystem::exists(test::FingerTapPath()),
                         "run scripts/setup.sh");
  HANDCAST_REQUIRE_ASSET(test::IwerHandPosePath("point"), "npm iwer not installed");
  SampleParseOptions strict;
  strict.clamp_to_limits = false;
  const SampleDecoder clamping(*rig), refusing(*rig, strict);
  auto frames = LoadLeapFrameObjects(test::FingerTapPath());
  ASSERT_TRUE(frames.ok()) << frames.status().ToString();
  int clamped_frames = 0;
  for (std::size_t i = 0; i < frames->objects.size(); ++i) {
    JointSample a, b;
    const protocol::SampleLeap frame{frames->objects[i].dump()};
    auto r = clamping.Decode(frame, &a);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    auto strict_r = refusing.Decode(frame, &b);
    if (r->clamped == 0) {
      EXPECT_TRUE(strict_r.ok()) << i;
      continue;
    }
    ++clamped_frames;
    ASSERT_FALSE(strict_r.ok()) << i;
    EXPECT_NE(
        strict_r.status().message().find("leap: the pose needs " + std::to_string(r->clamped) +
                                         " joint angles outside the rig's limits"),
        std::string::npos)
        << strict_r.status().message();
  }
  EXPECT_GT(clamped_frames, 50);
  auto pose = test::IwerHandPose("point", true);
  ASSERT_TRUE(pose.has_value());
  protocol::SampleJointPoses poses;
  for (const JointPoseInput& j : test::Placed(*pose, {0.1f, 1.2f, -0.4f}, glm::quat(1, 0, 0, 0)))
    poses.joints.push_back({static_cast<std::uint16_t>(j.index),
                            {j.position_m.x, j.position_m.y, j.position_m.z},
                            {j.orientation.x, j.orientation.y, j.orientation.z, j.orientation.w}});
  JointSample s;
  auto r = clamping.Decode(poses, &s);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_GE(r->clamped, 1);
  auto refused = refusing.Decode(poses, &s);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("joint_poses: the pose needs"), std::string::npos)
      << refused.status().message();
}

}  // namespace
}  // namespace handcast
