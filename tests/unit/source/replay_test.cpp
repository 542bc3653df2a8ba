#include "source/replay.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <glm/gtc/quaternion.hpp>

#include "pose/forward_kinematics.h"
#include "rig/rig_config.h"
#include "source/leap_to_angles.h"
#include "support/assets.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

// Eleven samples at t = 0, 0.1, ..., 1.0 s; joint 0 flexes by t radians, the root turns about +Y
// by t * 90 degrees.
std::vector<JointSample> Ramp() {
  std::vector<JointSample> out;
  for (int i = 0; i <= 10; ++i) {
    JointSample s = JointSample::Bind(3);
    s.t_s = 0.1 * i;
    s.angles_rad[0] = glm::vec3(static_cast<float>(s.t_s), 0.0f, -static_cast<float>(s.t_s));
    s.root_position_m = glm::vec3(static_cast<float>(s.t_s), 0.0f, 0.0f);
    s.root_rotation =
        glm::angleAxis(glm::radians(90.0f) * static_cast<float>(s.t_s), glm::vec3(0, 1, 0));
    out.push_back(s);
  }
  return out;
}

ReplayCursor MakeCursor() {
  auto c = ReplayCursor::Create(Ramp());
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  return std::move(c).value();
}

TEST(Replay, StartsPausedAtTheFirstSample) {
  ReplayCursor c = MakeCursor();
  EXPECT_DOUBLE_EQ(c.start_s(), 0.0);
  EXPECT_DOUBLE_EQ(c.end_s(), 1.0);
  EXPECT_NEAR(c.loop_period_s(), 1.1, 1e-12);  // + the median interval
  const ReplayState s = c.State(123.0);
  EXPECT_FALSE(s.playing);
  EXPECT_DOUBLE_EQ(s.position_s, 0.0);
}

TEST(Replay, TimingAtSpeedOneTwoAndAHalf) {
  ReplayCursor c = MakeCursor();
  c.Play(100.0);
  EXPECT_NEAR(c.Position(100.25), 0.25, 1e-12);
  ASSERT_TRUE(c.SetSpeed(100.25, 2.0).ok());
  EXPECT_NEAR(c.Position(100.35), 0.45, 1e-12);  // 0.25 + 0.1 * 2
  ASSERT_TRUE(c.SetSpeed(100.35, 0.5).ok());
  EXPECT_NEAR(c.Position(100.55), 0.55, 1e-12);  // 0.45 + 0.2 * 0.5
  EXPECT_DOUBLE_EQ(c.State(100.55).speed, 0.5);
}

TEST(Replay, SpeedMustBePositiveAndBounded) {
  ReplayCursor c = MakeCursor();
  c.Play(0.0);
  for (double bad : {0.0, -1.0, 100.0, std::nan(""), 1.0 / 32.0})
    EXPECT_EQ(c.SetSpeed(0.1, bad).code(), StatusCode::kInvalidArgument) << bad;
  EXPECT_DOUBLE_EQ(c.State(0.1).speed, 1.0);
  EXPECT_NEAR(c.Position(0.2), 0.2, 1e-12);  // refused calls change nothing
  EXPECT_TRUE(c.SetSpeed(0.2, kReplayMaxSpeed).ok());
  EXPECT_TRUE(c.SetSpeed(0.2, kReplayMinSpeed).ok());
}

TEST(Replay, PauseHoldsAndResumeContinues) {
  ReplayCursor c = MakeCursor();
  c.Play(10.0);
  c.Pause(10.3);
  EXPECT_NEAR(c.Position(50.0), 0.3, 1e-12);
  EXPECT_FALSE(c.State(50.0).playing);
  c.Resume(60.0);
  EXPECT_NEAR(c.Position(60.2), 0.5, 1e-12);
  EXPECT_TRUE(c.State(60.2).playing);
}

TEST(Replay, SeekClampsToTheRecording) {
  ReplayCursor c = MakeCursor();
  ASSERT_TRUE(c.Seek(0.0, 0.7).ok());
  EXPECT_NEAR(c.Position(5.0), 0.7, 1e-12);  // paused: stays
  c.Play(5.0);
  ASSERT_TRUE(c.Seek(5.5, 0.2).ok());  // playing: continues from there
  EXPECT_NEAR(c.Position(5.6), 0.3, 1e-12);
  ASSERT_TRUE(c.Seek(6.0, -3.0).ok());
  EXPECT_DOUBLE_EQ(c.Position(6.0), 0.0);
  ASSERT_TRUE(c.Seek(6.0, 99.0).ok());
  EXPECT_DOUBLE_EQ(c.Position(6.0), 1.0);
  EXPECT_EQ(c.Seek(6.0, std::nan("")).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(c.Seek(6.0, INFINITY).code(), StatusCode::kInvalidArgument);
}

TEST(Replay, StopsAtTheEndOrLoops) {
  ReplayCursor c = MakeCursor();
  c.Play(0.0);
  EXPECT_DOUBLE_EQ(c.Position(3.0), 1.0);
  ReplayState s = c.State(3.0);
  EXPECT_TRUE(s.ended);
  EXPECT_FALSE(s.playing);
  c.Play(3.0);  // after the end: from the start again
  EXPECT_NEAR(c.Position(3.4), 0.4, 1e-12);

  ReplayCursor l = MakeCursor();
  l.SetLoop(0.0, true);
  l.Play(0.0);
  EXPECT_NEAR(l.Position(1.05), 1.05, 1e-12);  // the last sample holds for one interval
  EXPECT_NEAR(l.Position(1.15), 0.05, 1e-12);  // then the first comes back
  EXPECT_NEAR(l.Position(2.2 + 0.3), 0.3, 1e-9);
  EXPECT_FALSE(l.State(1000.0).ended);
  JointSample out;
  l.Tick(1.05, &out);
  EXPECT_FLOAT_EQ(out.angles_rad[0].x, 1.0f);  // held, not blended toward the start
  l.SetLoop(1.15, false);                      // loop off keeps the position
  EXPECT_NEAR(l.Position(1.25), 0.15, 1e-12);
}

TEST(Replay, InterpolatesHalfwayBetweenTwoSamples) {
  ReplayCursor c = MakeCursor();
  JointSample out;
  c.SampleAt(0.45, &out);
  EXPECT_DOUBLE_EQ(out.t_s, 0.45);
  ASSERT_EQ(out.angles_rad.size(), 3u);
  EXPECT_NEAR(out.angles_rad[0].x, 0.45f, 1e-6f);
  EXPECT_NEAR(out.angles_rad[0].z, -0.45f, 1e-6f);
  EXPECT_NEAR(out.root_position_m.x, 0.45f, 1e-6f);
  // Slerp: 40.5 degrees about +Y, a unit quaternion.
  const glm::quat expect = glm::angleAxis(glm::radians(40.5f), glm::vec3(0, 1, 0));
  EXPECT_NEAR(std::fabs(glm::dot(out.root_rotation, expect)), 1.0f, 1e-6f);
  // On a sample exactly, and held outside the recording.
  c.SampleAt(0.3, &out);
  EXPECT_NEAR(out.angles_rad[0].x, 0.3f, 1e-6f);
  c.SampleAt(-5.0, &out);
  EXPECT_EQ(out.angles_rad[0].x, 0.0f);
  c.SampleAt(5.0, &out);
  EXPECT_EQ(out.angles_rad[0].x, 1.0f);
}

TEST(Replay, RootRotationTakesTheShortArc) {
  std::vector<JointSample> s(2, JointSample::Bind(1));
  s[1].t_s = 1.0;
  s[0].root_rotation = glm::angleAxis(glm::radians(10.0f), glm::vec3(0, 0, 1));
  s[1].root_rotation =
      -glm::angleAxis(glm::radians(30.0f), glm::vec3(0, 0, 1));  // same rotation, other sign
  auto c = ReplayCursor::Create(s);
  ASSERT_TRUE(c.ok());
  JointSample out;
  c->SampleAt(0.5, &out);
  EXPECT_NEAR(std::fabs(glm::dot(out.root_rotation,
                                 glm::angleAxis(glm::radians(20.0f), glm::vec3(0, 0, 1)))),
              1.0f, 1e-6f);
}

TEST(Replay, SameCallsAndClockGiveTheSameSamples) {
  auto run = [] {
    ReplayCursor c = MakeCursor();
    std::vector<JointSample> got;
    c.SetLoop(0.0, true);
    c.Play(0.0);
    for (int tick = 0; tick < 500; ++tick) {
      const double now = tick / 144.0;
      if (tick == 50) (void)c.SetSpeed(now, 1.7);
      if (tick == 120) c.Pause(now);
      if (tick == 150) c.Resume(now);
      if (tick == 300) (void)c.Seek(now, 0.33);
      JointSample s;
      c.Tick(now, &s);
      got.push_back(s);
    }
    return got;
  };
  const auto a = run(), b = run();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].t_s, b[i].t_s);
    EXPECT_EQ(a[i].angles_rad, b[i].angles_rad);
    EXPECT_EQ(a[i].root_rotation, b[i].root_rotation);
  }
}

TEST(Replay, AClockGoingBackwardsCountsAsNoTime) {
  ReplayCursor c = MakeCursor();
  c.Play(10.0);
  EXPECT_DOUBLE_EQ(c.Position(9.0), 0.0);
}

TEST(Replay, RefusesBadSampleLists) {
  EXPECT_FALSE(ReplayCursor::Create(std::vector<JointSample>{}).ok());
  auto s = Ramp();
  std::swap(s[2], s[3]);
  EXPECT_FALSE(ReplayCursor::Create(s).ok());
  s = Ramp();
  s[4].angles_rad.resize(2);
  EXPECT_FALSE(ReplayCursor::Create(s).ok());
  // A single sample plays (and loops) as a still.
  auto one = ReplayCursor::Create(std::vector<JointSample>{JointSample::Bind(1)});
  ASSERT_TRUE(one.ok());
  one->SetLoop(0.0, true);
  one->Play(0.0);
  EXPECT_DOUBLE_EQ(one->Position(5.0), 0.0);
}

// Why angles are lerped (replay.h): on the real finger-tap recording, halfway between
// neighbouring samples, the rotation of lerped angles and the slerp of the two rotations agree
// (within 0.25 degrees: the thumb's IP joint, whose abduction and twist now go to 10 and 12
// degrees instead of 5, is the worst; with the old +-5 limits it was 0.09).
TEST(Replay, LerpedAnglesMatchSlerpedRotationsOnRealData) {
  auto loaded = LoadRig(test::RigPath("webxr-right.json"));
  HANDCAST_REQUIRE_ASSET(loaded.ok() && std::filesystem::exists(test::FingerTapPath()),
                         "WebXR hand or finger-tap not installed (run scripts/setup.sh)");
  const Rig& rig = loaded->rig;
  auto samples = ConvertLeapRecording(test::FingerTapPath(), rig);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  auto c = ReplayCursor::Create(*samples);
  ASSERT_TRUE(c.ok());
  double worst_deg = 0.0;
  JointSample mid;
  for (std::size_t i = 0; i + 1 < samples->size(); ++i) {
    const JointSample& a = (*samples)[i];
    const JointSample& b = (*samples)[i + 1];
    c->SampleAt(0.5 * (a.t_s + b.t_s), &mid);
    for (std::size_t j = 0; j < a.angles_rad.size(); ++j) {
      const glm::quat lerped = JointDelta(rig.axes, mid.angles_rad[j]);
      const glm::quat slerped = glm::slerp(JointDelta(rig.axes, a.angles_rad[j]),
                                           JointDelta(rig.axes, b.angles_rad[j]), 0.5f);
      const float d = std::min(1.0f, std::fabs(glm::dot(lerped, slerped)));
      worst_deg = std::max(
          worst_deg, 2.0 * std::acos(static_cast<double>(d)) * 180.0 / 3.14159265358979323846);
    }
  }
  std::printf(
      "[ lerp/slerp ] finger-tap: worst per-joint difference halfway between samples %.4f deg\n",
      worst_deg);
  EXPECT_LT(worst_deg, 0.5);
}

}  // namespace
}  // namespace handcast
