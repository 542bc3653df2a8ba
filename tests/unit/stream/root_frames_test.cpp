// Hands anywhere (issue 15): a hand far from the origin arrives where it is, at the stream's full
// precision, with no vertex clamped. A root-frame stream encodes the mesh about the hand's root
// and sends the root with each FRAME; its decoded mesh is compared with an absolute stream whose
// box is placed around the hand (an independent path), and its fingertips with the tip joints
// a headset would report. An absolute stream with the default box clamps that hand, and counts
// it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <glm/geometric.hpp>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "codec/frame_decoder.h"
#include "pose/joint_poses.h"
#include "protocol/cpp/codec.h"
#include "rig/webxr_joints.h"
#include "stream/stream.h"
#include "support/assets.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

class FakeViewer : public Connection {
 public:
  explicit FakeViewer(std::uint64_t id) : Connection(id, "test", Transport::kTcp) {}
  void SendControl(SharedBytes) override {}
  void SendFrame(OutboundFrame frame) override { frames.push_back(std::move(frame)); }
  void Close(std::string) override {}
  void Terminate() override {}
  std::vector<OutboundFrame> frames;
};

FrameCodecOptions GridOf(const protocol::StreamInfo& s) {
  FrameCodecOptions o;
  o.box.origin_m = {s.grid_origin_m[0], s.grid_origin_m[1], s.grid_origin_m[2]};
  o.box.range_m = s.grid_range_m;
  o.position_bits = s.position_bits;
  o.compression_bits = s.compression_bits;
  return o;
}

void DecodeAll(const FakeViewer& v, std::size_t& from, FrameDecoder& dec, bool expect_root) {
  for (; from < v.frames.size(); ++from) {
    auto view = protocol::DecodeFrameView(*v.frames[from].bytes);
    ASSERT_TRUE(view.ok()) << view.status().ToString();
    EXPECT_EQ(view->header.root, expect_root);
    auto kind = dec.DecodeFramePayload(view->payload, view->header.root);
    ASSERT_TRUE(kind.ok()) << kind.status().ToString();
  }
}

StreamSettings HandSettings(const std::string& rig, bool root_frames) {
  StreamSettings s;
  s.name = "hand";
  s.rig = test::RigPath(rig);
  s.lod_levels = {0};
  s.live = true;
  s.keyframe_interval = 3;
  s.codec.root_frames = root_frames;
  return s;
}

// A pose within the rig's limits, the hand at `at` turned by a random rotation.
JointSample PoseAt(const Rig& rig, std::mt19937& rng, const glm::vec3& at) {
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  const int wrist = rig.skeleton.Find("wrist");
  for (int j = 0; j < rig.skeleton.joint_count(); ++j) {
    if (j == wrist) continue;
    const JointLimitsDeg& l = rig.limits[static_cast<std::size_t>(j)];
    std::uniform_real_distribution<float> flex(std::max(l.min[0], 0.0f), std::min(l.max[0], 60.0f));
    s.angles_rad[static_cast<std::size_t>(j)].x = glm::radians(flex(rng));
  }
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  s.root_rotation = glm::normalize(glm::quat(u(rng), u(rng), u(rng), u(rng)));
  s.root_position_m = at;
  return s;
}

const glm::vec3 kRoomPositions[] = {
    {0.0f, 0.0f, 0.0f},  {0.15f, 1.25f, -0.35f}, {0.3f, 1.1f, -0.5f},
    {2.5f, 1.4f, -3.0f}, {-9.5f, 1.0f, 9.5f},    {9.9f, -9.9f, 9.9f},
};

class RootFrames : public ::testing::TestWithParam<const char*> {};

TEST_P(RootFrames, TheMeshArrivesWhereTheHandIsUnclamped) {
  const std::string rig_file = GetParam();
  HANDCAST_REQUIRE_ASSET(test::RigPath(rig_file), "rig missing");
  auto rooted = Stream::Create(1, HandSettings(rig_file, true), "");
  HANDCAST_REQUIRE_ASSET(
      rooted.ok(), "WebXR hand not installed (scripts/setup.sh): " << rooted.status().ToString());
  Stream& s = **rooted;
  EXPECT_TRUE(s.Info().root_frames);
  const Rig& rig = s.rig();
  std::mt19937 rng(15);
  const float step = s.Info().grid_range_m / static_cast<float>((1 << s.Info().position_bits) - 1);
  int tick = 0;
  float worst_all = 0.0f;
  for (const glm::vec3& at : kRoomPositions) {
    SCOPED_TRACE("hand at (" + std::to_string(at.x) + ", " + std::to_string(at.y) + ", " +
                 std::to_string(at.z) + ")");
    const JointSample pose = PoseAt(rig, rng, at);
    // The reference: an absolute stream whose box is placed about this hand.
    StreamSettings abs = HandSettings(rig_file, false);
    abs.codec.box = s.settings().codec.box;
    abs.codec.box.origin_m += at;
    auto absolute = Stream::Create(2, abs, "");
    ASSERT_TRUE(absolute.ok()) << absolute.status().ToString();
    Stream& a = **absolute;
    auto v = std::make_shared<FakeViewer>(1), w = std::make_shared<FakeViewer>(2);
    ASSERT_TRUE(s.Subscribe(v, 0).ok());
    ASSERT_TRUE(a.Subscribe(w, 0).ok());
    FrameDecoder dv(GridOf(s.Info())), dw(GridOf(a.Info()));
    std::size_t nv = 0, nw = 0;
    for (int k = 0; k < 4; ++k) {  // a keyframe and updates
      ++tick;
      const auto us = static_cast<std::uint64_t>(tick) * 16667u;
      JointSample p = pose;
      p.angles_rad[5].x += 0.01f * static_cast<float>(k);
      s.live_source()->Publish(p, us, us);
      a.live_source()->Publish(p, us, us);
      s.Tick(tick / 60.0, us);
      a.Tick(tick / 60.0, us);
      DecodeAll(*v, nv, dv, true);
      DecodeAll(*w, nw, dw, false);
      ASSERT_EQ(dv.frame().vertex_count(), dw.frame().vertex_count());
      float worst = 0.0f;
      for (std::size_t i = 0; i < dv.frame().vertex_count(); ++i)
        worst =
            std::max(worst, glm::distance(dv.frame().positions_m[i], dw.frame().positions_m[i]));
      // Both within half a step of the deformed vertex, plus the reference's own float error:
      // it deforms and quantises at up to 10 m from the origin, where a float's step is 1 µm
      // (the root frames deform about the origin).
      EXPECT_LE(worst, step + 1.5e-5f) << "tick " << tick;
      worst_all = std::max(worst_all, worst);
    }
    EXPECT_EQ(a.counters().clamped_vertices.load(), 0u) << "the reference box holds the hand";
    // Every fingertip within 15 mm of the tip joint a headset reports for this pose.
    auto joints = WebXrJointPosesOf(rig, pose);
    ASSERT_TRUE(joints.ok()) << joints.status().ToString();
    for (const JointPoseInput& j : *joints) {
      if (j.index != 4 && j.index != 9 && j.index != 14 && j.index != 19 && j.index != 24) continue;
      float nearest = 1e9f;
      for (const glm::vec3& p : dv.frame().positions_m)
        nearest = std::min(nearest, glm::distance(p, j.position_m));
      EXPECT_LE(nearest, 0.015f) << "tip joint " << j.index;
    }
    s.Unsubscribe(v->id());
  }
  EXPECT_EQ(s.counters().clamped_vertices.load(), 0u);
  EXPECT_EQ(s.counters().clamped_frames.load(), 0u);
  std::printf(
      "root frames vs an absolute box about the hand: worst vertex %.1f um (step %.1f um)\n",
      worst_all * 1e6f, step * 1e6f);
}

TEST_P(RootFrames, AnAbsoluteBoxThatDoesNotHoldTheHandCountsItsClamps) {
  const std::string rig_file = GetParam();
  auto absolute = Stream::Create(1, HandSettings(rig_file, false), "");
  HANDCAST_REQUIRE_ASSET(absolute.ok(), "WebXR hand not installed (scripts/setup.sh): "
                                            << absolute.status().ToString());
  Stream& a = **absolute;
  EXPECT_FALSE(a.Info().root_frames);
  std::mt19937 rng(7);
  auto v = std::make_shared<FakeViewer>(1);
  ASSERT_TRUE(a.Subscribe(v, 0).ok());
  a.live_source()->Publish(PoseAt(a.rig(), rng, {0.15f, 1.25f, -0.35f}), 1, 1);
  a.Tick(0.0, 1);
  EXPECT_EQ(a.counters().clamped_frames.load(), 1u);
  EXPECT_GT(a.counters().clamped_vertices.load(), 1000u) << "the whole hand is outside the box";
}

INSTANTIATE_TEST_SUITE_P(BothHands, RootFrames,
                         ::testing::Values("webxr-right.json", "webxr-left.json"),
                         [](const auto& p) {
                           return std::string(p.param).find("left") != std::string::npos
                                      ? std::string("left")
                                      : std::string("right");
                         });

}  // namespace
}  // namespace handcast
