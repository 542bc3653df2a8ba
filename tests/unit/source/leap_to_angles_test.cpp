#include "source/leap_to_angles.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <glm/geometric.hpp>
#include <map>
#include <string>
#include <vector>

#include "pose/forward_kinematics.h"
#include "rig/rig_config.h"
#include "support/assets.h"
#include "unit/source/leap_hands.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

using test::HandFromRig;
using test::Pose;
using test::Position;

const Rig* LoadOnce(const std::string& file) {
  static std::map<std::string, std::unique_ptr<Rig>> cache;
  auto& slot = cache[file];
  if (!slot) {
    auto loaded = LoadRig(test::RigPath(file));
    if (!loaded.ok()) return nullptr;
    slot = std::make_unique<Rig>(std::move(loaded->rig));
  }
  return slot.get();
}

#define REQUIRE_RIG(var, file)     \
  const Rig* var = LoadOnce(file); \
  HANDCAST_REQUIRE_ASSET(var, file << " not loadable (run scripts/setup.sh)")

int ChildOf(const Skeleton& sk, int j) {
  for (int c = 0; c < sk.joint_count(); ++c)
    if (sk.parents[static_cast<std::size_t>(c)] == j) return c;
  return -1;
}

double AngleDeg(const glm::vec3& a, const glm::vec3& b) {
  return std::acos(std::clamp(static_cast<double>(glm::dot(glm::normalize(a), glm::normalize(b))),
                              -1.0, 1.0)) *
         180.0 / 3.14159265358979323846;
}

// For every bone Leap gives: the angle between the rig's posed bone (FK of the sample) and the
// Leap bone, both in the rig frame (the posed wrist frame is the Leap palm frame, so this is the
// same angle in the hand's frame).
std::vector<double> BoneErrorsDeg(const Rig& rig, const LeapToAngles& conv, const LeapHand& hand,
                                  const JointSample& s, std::vector<std::string>* names = nullptr) {
  const auto posed = Pose(rig, s);
  std::vector<double> errors;
  for (int j = 0; j < rig.skeleton.joint_count(); ++j) {
    const auto leap = conv.LeapBoneDirection(hand, j);
    if (!leap) continue;
    const int child = ChildOf(rig.skeleton, j);
    errors.push_back(AngleDeg(Position(posed, child) - Position(posed, j), *leap));
    if (names) names->push_back(rig.skeleton.names[static_cast<std::size_t>(j)]);
  }
  return errors;
}

LeapConversionOptions IdentityDevice() {
  LeapConversionOptions o;
  o.device_to_rig.origin_mm = glm::vec3(0.0f);
  return o;
}

TEST(LeapToAngles, TellsTheRigsHand) {
  REQUIRE_RIG(right, "webxr-right.json");
  REQUIRE_RIG(left, "webxr-left.json");
  EXPECT_EQ(*RigHandedness(*right), LeapHandType::kRight);
  EXPECT_EQ(*RigHandedness(*left), LeapHandType::kLeft);
}

TEST(LeapToAngles, TheBindPoseComesBackAsZeroAngles) {
  REQUIRE_RIG(rig, "webxr-right.json");
  auto conv = LeapToAngles::Create(*rig, IdentityDevice());
  ASSERT_TRUE(conv.ok()) << conv.status().ToString();
  const LeapHand hand = HandFromRig(*rig, rig->skeleton.bind_world, LeapHandType::kRight);
  int clamped = 0;
  auto s = conv->Convert(hand, 0.0, &clamped);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  for (std::size_t j = 0; j < s->angles_rad.size(); ++j)
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(s->angles_rad[j][k], 0.0f, 1e-4f) << rig->skeleton.names[j] << "[" << k << "]";
  EXPECT_NEAR(glm::length(s->root_position_m), 0.0f, 1e-6f);
  EXPECT_NEAR(std::fabs(s->root_rotation.w), 1.0f, 1e-6f);
  EXPECT_EQ(clamped, 0);
}

TEST(LeapToAngles, RecoversKnownAnglesFromPositions) {
  REQUIRE_RIG(rig, "webxr-right.json");
  auto conv = LeapToAngles::Create(*rig, IdentityDevice());
  ASSERT_TRUE(conv.ok());
  const Skeleton& sk = rig->skeleton;
  JointSample truth = JointSample::Bind(sk.joint_count());
  auto set = [&](const char* name, float flex, float abd) {
    truth.angles_rad[static_cast<std::size_t>(sk.Find(name))] =
        glm::radians(glm::vec3(flex, abd, 0.0f));
  };
  set("index-finger-phalanx-proximal", 35, 8);
  set("index-finger-phalanx-intermediate", 60, 0);
  set("index-finger-phalanx-distal", 30, 0);
  set("middle-finger-phalanx-proximal", 80, -5);
  set("middle-finger-phalanx-intermediate", 100, 0);
  set("ring-finger-metacarpal", 10, 3);
  set("ring-finger-phalanx-proximal", -20, 10);
  set("pinky-finger-phalanx-intermediate", 45, 0);
  set("thumb-metacarpal", 30, -25);
  set("thumb-phalanx-proximal", 20, 5);
  set("thumb-phalanx-distal", 40, 0);
  truth.root_rotation = glm::angleAxis(glm::radians(70.0f), glm::normalize(glm::vec3(1, 2, -1)));
  truth.root_position_m = {0.1f, -0.2f, 0.05f};
  const LeapHand hand = HandFromRig(*rig, Pose(*rig, truth), LeapHandType::kRight);
  auto s = conv->Convert(hand, 0.0);
  ASSERT_TRUE(s.ok());
  for (std::size_t j = 0; j < truth.angles_rad.size(); ++j) {
    if (sk.names[j].ends_with("-tip") || sk.names[j] == "wrist") continue;
    EXPECT_NEAR(glm::degrees(s->angles_rad[j].x), glm::degrees(truth.angles_rad[j].x), 0.05)
        << sk.names[j];
    EXPECT_NEAR(glm::degrees(s->angles_rad[j].y), glm::degrees(truth.angles_rad[j].y), 0.05)
        << sk.names[j];
  }
  EXPECT_NEAR(std::fabs(glm::dot(s->root_rotation, truth.root_rotation)), 1.0f, 1e-5f);
  EXPECT_NEAR(glm::distance(s->root_position_m, truth.root_position_m), 0.0f, 1e-5f);
  for (double e : BoneErrorsDeg(*rig, *conv, hand, *s)) EXPECT_LT(e, 0.05);
}

TEST(LeapToAngles, WrongHandIsRefused) {
  REQUIRE_RIG(rig, "webxr-right.json");
  auto conv = LeapToAngles::Create(*rig);
  ASSERT_TRUE(conv.ok());
  LeapHand left;
  left.type = LeapHandType::kLeft;
  EXPECT_EQ(conv->Convert(left, 0.0).status().code(), StatusCode::kInvalidArgument);
  REQUIRE_RIG(left_rig, "webxr-left.json");
  HANDCAST_REQUIRE_ASSET(test::FingerTapPath(), "finger-tap not installed");
  LeapConversionReport report;
  auto samples = ConvertLeapRecording(test::FingerTapPath(), *left_rig, {}, &report);
  ASSERT_FALSE(samples.ok());
  EXPECT_EQ(samples.status().code(), StatusCode::kNotFound);
  EXPECT_NE(samples.status().message().find("no left hand"), std::string::npos)
      << samples.status().message();
  EXPECT_EQ(report.without_hand, 89);
}

struct Stats {
  double median = 0, p95 = 0, max = 0;
  std::size_t n = 0;
};
Stats Summarise(std::vector<double> v) {
  Stats s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.n = v.size();
  s.median = v[v.size() / 2];
  s.p95 = v[v.size() * 95 / 100];
  s.max = v.back();
  return s;
}

struct RecordingResult {
  Stats errors;
  std::vector<JointSample> samples;
  LeapConversionReport report;
  float pip_min_deg = 1e9f, pip_max_deg = -1e9f, mcp_min_deg = 1e9f, mcp_max_deg = -1e9f;
};

RecordingResult ConvertAndMeasure(const Rig& rig, const std::string& path,
                                  const std::string& label) {
  RecordingResult r;
  auto conv = LeapToAngles::Create(rig);
  EXPECT_TRUE(conv.ok()) << conv.status().ToString();
  auto rec = LoadLeapRecording(path);
  EXPECT_TRUE(rec.ok()) << rec.status().ToString();
  if (!conv.ok() || !rec.ok()) return r;
  auto samples = ConvertLeapFrames(*rec, *conv, &r.report);
  EXPECT_TRUE(samples.ok()) << samples.status().ToString();
  if (!samples.ok()) return r;
  r.samples = *samples;
  std::vector<double> all;
  std::size_t next = 0;
  const Skeleton& sk = rig.skeleton;
  for (const LeapFrame& f : rec->frames) {
    const LeapHand* hand = f.FindHand(conv->hand_type());
    if (!hand) continue;
    const JointSample& s = r.samples[next++];
    EXPECT_DOUBLE_EQ(s.t_s, f.t_s);
    for (double e : BoneErrorsDeg(rig, *conv, *hand, s)) all.push_back(e);
    for (std::size_t j = 0; j < s.angles_rad.size(); ++j)
      for (int k = 0; k < 3; ++k) {
        const double deg = static_cast<double>(s.angles_rad[j][k]) * 180.0 / 3.14159265358979323846;
        EXPECT_GE(deg, rig.limits[j].min[k]) << sk.names[j];
        EXPECT_LE(deg, rig.limits[j].max[k]) << sk.names[j];
      }
    for (const char* finger : {"index", "middle", "ring", "pinky"}) {
      const float pip =
          glm::degrees(s.angles_rad[static_cast<std::size_t>(sk.Find(
                                        std::string(finger) + "-finger-phalanx-intermediate"))]
                           .x);
      const float mcp =
          glm::degrees(s.angles_rad[static_cast<std::size_t>(
                                        sk.Find(std::string(finger) + "-finger-phalanx-proximal"))]
                           .x);
      r.pip_min_deg = std::min(r.pip_min_deg, pip);
      r.pip_max_deg = std::max(r.pip_max_deg, pip);
      r.mcp_min_deg = std::min(r.mcp_min_deg, mcp);
      r.mcp_max_deg = std::max(r.mcp_max_deg, mcp);
    }
  }
  r.errors = Summarise(all);
  std::printf(
      "[ accuracy ] %-28s %s hand: %d samples, %zu bones: bone-direction error median %.2f, "
      "p95 %.2f, max %.2f deg; clamped %d; MCP flex %.0f..%.0f, PIP flex %.0f..%.0f deg\n",
      label.c_str(), LeapHandTypeName(conv->hand_type()), r.report.converted, r.errors.n,
      r.errors.median, r.errors.p95, r.errors.max, r.report.clamped, r.mcp_min_deg, r.mcp_max_deg,
      r.pip_min_deg, r.pip_max_deg);
  return r;
}

TEST(LeapToAngles, FingerTapBonesFollowTheLeapBones) {
  REQUIRE_RIG(rig, "webxr-right.json");
  HANDCAST_REQUIRE_ASSET(test::FingerTapPath(), "finger-tap not installed");
  const RecordingResult r = ConvertAndMeasure(*rig, test::FingerTapPath(), "finger-tap-54fps");
  EXPECT_EQ(r.report.converted, 89);
  EXPECT_EQ(r.errors.n, 89u * 19u);  // metacarpals too: format 2 has carpPosition
  EXPECT_LT(r.errors.median, 1.0);
  EXPECT_LT(r.errors.max, 5.0);
  // The wrist frame is the Leap palm frame; the palm centre sits on palmPosition.
  auto rec = LoadLeapRecording(test::FingerTapPath());
  ASSERT_TRUE(rec.ok());
  const LeapHand& hand = rec->frames[40].hands[0];
  const auto posed = Pose(*rig, r.samples[40]);
  const glm::mat4& w = posed[static_cast<std::size_t>(rig->skeleton.Find("wrist"))];
  const DeviceToRig d2r;
  EXPECT_LT(AngleDeg(-glm::vec3(w[2]), d2r.Direction(hand.direction)), 0.01);
  // Root motion alone (the metacarpals' own angles move the knuckles) puts the rig's palm centre,
  // the middle of the middle metacarpal, on palmPosition.
  JointSample root_only = JointSample::Bind(rig->skeleton.joint_count());
  root_only.root_position_m = r.samples[40].root_position_m;
  root_only.root_rotation = r.samples[40].root_rotation;
  const auto moved = Pose(*rig, root_only);
  const glm::vec3 palm =
      0.5f * (Position(moved, rig->skeleton.Find("middle-finger-metacarpal")) +
              Position(moved, rig->skeleton.Find("middle-finger-phalanx-proximal")));
  EXPECT_LT(glm::distance(palm, d2r.Point(hand.palm_position_m)), 1e-5f);
}

TEST(LeapToAngles, SharedRecordingsBonesFollowTheLeapBones) {
  REQUIRE_RIG(right, "webxr-right.json");
  REQUIRE_RIG(left, "webxr-left.json");
  HANDCAST_OPTIONAL_SHARED_DATA(test::SharedRecording(""),
                                test::SharedRecording("")
                                    << " is absent (it is only on developers' machines)");
  struct Case {
    const char* file;
    const Rig* rig;
    double max_bound;  // degrees
  };
  // confidence2 is the recording whose tracking confidence drops: Leap's own skeleton then bends
  // fingers sideways beyond the rig's hinge limits, so only its median and p95 are bounded.
  const Case cases[] = {
      {"grab.json.lz", right, 8.0},
      {"pinch-57fps.json.lz", right, 8.0},
      {"HandSplay-110fps.json.lz", right, 12.0},
      {"Waiting-110fps.json.lz", right, 8.0},
      {"three-claps.json.lz", right, 8.0},
      {"three-claps.json.lz", left, 8.0},
      {"confidence2-49fps.json.lz", right, 90.0},
      {"confidence2-49fps.json.lz", left, 90.0},
  };
  for (const Case& c : cases) {
    const RecordingResult r =
        ConvertAndMeasure(*c.rig, test::SharedRecording(c.file),
                          std::string(c.file).substr(0, std::string(c.file).find('.')));
    EXPECT_LT(r.errors.median, 1.0) << c.file;
    EXPECT_LT(r.errors.p95, 10.0) << c.file;
    EXPECT_LT(r.errors.max, c.max_bound) << c.file;
    if (std::string(c.file) == "grab.json.lz") {
      // README: MCP -16...56, PIP 3...83 degrees while the hand closes into a fist twice.
      EXPECT_LT(r.pip_min_deg, 10.0f);
      EXPECT_GT(r.pip_max_deg, 70.0f);
      EXPECT_LT(r.pip_max_deg, 95.0f);
      EXPECT_GT(r.mcp_max_deg, 40.0f);
    }
  }
}

}  // namespace
}  // namespace handcast
