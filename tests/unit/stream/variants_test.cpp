// Per-subscription variants (issue 11; PROTOCOL.md section 5, SUBSCRIBE): a stream with wrinkles
// offers its mesh without them; a tick computes and encodes each (level, variant) that has a
// viewer, and only those, once for all its viewers; the variant without wrinkles is exactly a
// stream configured without wrinkles; a stream without curves offers nothing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "codec/frame_decoder.h"
#include "protocol/cpp/codec.h"
#include "stream/stream.h"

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

void DecodeNew(const FakeViewer& v, std::size_t& from, FrameDecoder& dec) {
  for (; from < v.frames.size(); ++from) {
    auto view = protocol::DecodeFrameView(*v.frames[from].bytes);
    ASSERT_TRUE(view.ok()) << view.status().ToString();
    auto kind = dec.DecodeFramePayload(view->payload, view->header.root);
    ASSERT_TRUE(kind.ok()) << kind.status().ToString();
  }
}

// The finger with its wrinkle curves (configs/rigs/finger.json), at level 1.
StreamSettings FingerWithCurves(const std::string& name, bool wrinkles) {
  StreamSettings s;
  s.name = name;
  s.rig = std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/finger.json";
  s.lod_levels = {0, 1};
  s.live = true;
  s.keyframe_interval = 20;
  s.wrinkles = wrinkles;
  return s;
}

JointSample Pose(const Stream& stream, int tick) {
  JointSample j = JointSample::Bind(stream.rig().skeleton.joint_count());
  for (std::size_t k = 0; k < j.angles_rad.size(); ++k)
    j.angles_rad[k].x =
        0.9f + 0.4f * std::sin(0.2f * static_cast<float>(tick) + static_cast<float>(k));
  return j;
}

bool SameMesh(const DecodedFrame& a, const DecodedFrame& b) {
  return a.positions_m.size() == b.positions_m.size() && a.compression == b.compression &&
         std::memcmp(a.positions_m.data(), b.positions_m.data(),
                     a.positions_m.size() * sizeof(glm::vec3)) == 0;
}

TEST(StreamVariants, OfferedOnlyWhereTheRigHasCurvesAndWrinklesAreOn) {
  auto with = Stream::Create(1, FingerWithCurves("finger", true), "");
  auto off = Stream::Create(2, FingerWithCurves("finger-off", false), "");
  StreamSettings bare;
  bare.name = "bare";
  bare.rig = "builtin:finger";  // no curves
  bare.lod_levels = {0};
  bare.live = true;
  auto none = Stream::Create(3, bare, "");
  ASSERT_TRUE(with.ok() && off.ok() && none.ok());
  EXPECT_EQ((*with)->Info().options, protocol::kOptionNoWrinkles);
  EXPECT_EQ((*off)->Info().options, 0u);
  EXPECT_EQ((*none)->Info().options, 0u);
  auto v = std::make_shared<FakeViewer>(1);
  EXPECT_TRUE((*with)->Subscribe(v, 0, protocol::kOptionNoWrinkles).ok());
  const Status refused = (*none)->Subscribe(v, 0, protocol::kOptionNoWrinkles);
  EXPECT_FALSE(refused.ok());
  EXPECT_NE(refused.message().find("no_wrinkles"), std::string::npos) << refused.message();
  EXPECT_EQ((*none)->subscriber_count(), 0u) << "nothing subscribed by a refused SUBSCRIBE";
  EXPECT_FALSE((*with)->Subscribe(v, 0, 0x2u).ok()) << "an option the stream does not know";
}

TEST(StreamVariants, OnlyWatchedVariantsAreComputedAndTheyMatchTheirOwnStreams) {
  auto both = Stream::Create(1, FingerWithCurves("finger", true), "");
  auto plain = Stream::Create(2, FingerWithCurves("finger-plain", false), "");
  ASSERT_TRUE(both.ok() && plain.ok()) << both.status().ToString();
  Stream& s = **both;
  Stream& p = **plain;
  auto on = std::make_shared<FakeViewer>(1), off = std::make_shared<FakeViewer>(2),
       off2 = std::make_shared<FakeViewer>(3), ref = std::make_shared<FakeViewer>(4);
  ASSERT_TRUE(p.Subscribe(ref, 1).ok());
  FrameDecoder d_on(GridOf(s.Info())), d_off(GridOf(s.Info())), d_off2(GridOf(s.Info())),
      d_ref(GridOf(p.Info()));
  std::size_t n_on = 0, n_off = 0, n_off2 = 0, n_ref = 0;
  std::uint64_t encoded = s.counters().frames_encoded.load();
  for (int tick = 1; tick <= 60; ++tick) {
    SCOPED_TRACE("tick " + std::to_string(tick));
    const auto us = static_cast<std::uint64_t>(tick) * 16667u;
    if (tick == 5) {
      ASSERT_TRUE(s.Subscribe(on, 1).ok());
    }
    if (tick == 15) {
      ASSERT_TRUE(s.Subscribe(off, 1, protocol::kOptionNoWrinkles).ok());
    }
    if (tick == 25) {
      ASSERT_TRUE(s.Subscribe(off2, 1, protocol::kOptionNoWrinkles).ok());
    }
    if (tick == 40) s.Unsubscribe(on->id());
    if (tick == 50) {
      s.Unsubscribe(off->id());
      s.Unsubscribe(off2->id());
    }
    s.live_source()->Publish(Pose(s, tick), us, us);
    p.live_source()->Publish(Pose(p, tick), us, us);
    s.Tick(static_cast<double>(tick) / 60.0, us);
    p.Tick(static_cast<double>(tick) / 60.0, us);
    // Frames encoded this tick: one per watched (level, variant), none for the unwatched.
    const std::uint64_t now = s.counters().frames_encoded.load();
    const std::uint64_t expected = (tick >= 5 && tick < 40 ? 1u : 0u) + (tick >= 15 && tick < 50);
    EXPECT_EQ(now - encoded, expected);
    encoded = now;
    DecodeNew(*ref, n_ref, d_ref);
    if (tick >= 5 && tick < 40) DecodeNew(*on, n_on, d_on);
    if (tick >= 15 && tick < 50) {
      DecodeNew(*off, n_off, d_off);
      // The variant without wrinkles is the stream configured without wrinkles, exactly.
      ASSERT_TRUE(SameMesh(d_off.frame(), d_ref.frame()));
    }
    if (tick >= 25 && tick < 50) {
      DecodeNew(*off2, n_off2, d_off2);
      ASSERT_TRUE(SameMesh(d_off2.frame(), d_off.frame()));
    }
    if (tick >= 15 && tick < 40) {
      // Two variants of one tick: different geometry (the folds), the same stretch map.
      EXPECT_FALSE(SameMesh(d_on.frame(), d_off.frame()));
      EXPECT_EQ(d_on.frame().compression, d_off.frame().compression);
    }
  }
  // The second viewer of the variant shared its messages: the keyframe it joined with is the
  // variant's cached one (no keyframe encoded for it).
  ASSERT_FALSE(off2->frames.empty());
  bool shared = false;
  for (const auto& f : off->frames) shared = shared || f.bytes == off2->frames.front().bytes;
  EXPECT_TRUE(shared);
}

}  // namespace
}  // namespace handcast
