// Stream::Tick's encoding as viewers see it: the record's grid is the encoders' grid, and in a
// kFromKeyframe stream a viewer that joins late gets the keyframe every other viewer holds (the
// reference of the updates) and then the current update, so all viewers reconstruct the same
// mesh, tick after tick, and the same mesh as a kPositions stream of the same samples.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "codec/frame_decoder.h"
#include "codec/meshopt_update.h"
#include "net/outbound_queue.h"
#include "protocol/cpp/codec.h"
#include "stream/stream.h"

namespace handcast {
namespace {

// A connection that keeps the frames it is given.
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

// Decodes the frames a viewer got since `from`; returns the kinds in order.
std::vector<PayloadKind> DecodeNew(const FakeViewer& v, std::size_t& from, FrameDecoder& dec) {
  std::vector<PayloadKind> kinds;
  for (; from < v.frames.size(); ++from) {
    auto view = protocol::DecodeFrameView(*v.frames[from].bytes);
    EXPECT_TRUE(view.ok()) << view.status().ToString();
    if (!view.ok()) return kinds;
    EXPECT_EQ(view->header.keyframe, v.frames[from].keyframe);
    auto kind = dec.DecodeFramePayload(view->payload, view->header.root);
    EXPECT_TRUE(kind.ok()) << kind.status().ToString();
    if (kind.ok()) kinds.push_back(*kind);
  }
  return kinds;
}

StreamSettings FingerSettings(DeltaFormat format) {
  StreamSettings s;
  s.name = "finger";
  s.rig = "builtin:finger";
  s.lod_levels = {1};
  s.live = true;
  s.keyframe_interval = 50;
  s.codec.delta_format = format;
  return s;
}

JointSample Pose(const Stream& stream, int tick) {
  JointSample j = JointSample::Bind(stream.rig().skeleton.joint_count());
  for (std::size_t k = 0; k < j.angles_rad.size(); ++k)
    j.angles_rad[k].x =
        0.4f + 0.3f * std::sin(0.3f * static_cast<float>(tick) + static_cast<float>(k));
  return j;
}

bool SameMesh(const DecodedFrame& a, const DecodedFrame& b) {
  return a.positions_m.size() == b.positions_m.size() && a.compression == b.compression &&
         std::memcmp(a.positions_m.data(), b.positions_m.data(),
                     a.positions_m.size() * sizeof(glm::vec3)) == 0;
}

TEST(StreamCodec, RecordCarriesTheEncodersGridAndFormat) {
  auto stream = Stream::Create(1, FingerSettings(DeltaFormat::kFromKeyframe), "");
  ASSERT_TRUE(stream.ok()) << stream.status().ToString();
  const protocol::StreamInfo info = (*stream)->Info();
  EXPECT_EQ(info.delta_format, protocol::DeltaFormat::kFromKeyframe);
  EXPECT_EQ(info.position_bits, 14);
  EXPECT_EQ(info.compression_bits, 8);
  EXPECT_GT(info.grid_range_m, 0.0f);
  // The box as Draco rounds it: rounding it again changes nothing.
  const QuantizationBox box = GridOf(info).box;
  const QuantizationBox again = box.RoundedForDraco();
  EXPECT_EQ(again.origin_m, box.origin_m);
  EXPECT_EQ(again.range_m, box.range_m);
  // The record round-trips through the protocol.
  std::vector<std::uint8_t> bytes;
  protocol::EncodeMessage(protocol::StreamAdvertise{info}, bytes);
  auto decoded = protocol::DecodeMessage(bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  EXPECT_EQ(std::get<protocol::StreamAdvertise>(*decoded).stream, info);
  EXPECT_EQ(StreamSettings{}.codec.delta_format, DeltaFormat::kFromKeyframe) << "the default";
}

TEST(StreamCodec, LateJoinerSharesTheKeyframeAndEveryoneSeesTheSameMesh) {
  auto keyed = Stream::Create(1, FingerSettings(DeltaFormat::kFromKeyframe), "");
  auto floats = Stream::Create(2, FingerSettings(DeltaFormat::kPositions), "");
  ASSERT_TRUE(keyed.ok() && floats.ok());
  Stream& s = **keyed;
  Stream& p = **floats;
  auto a = std::make_shared<FakeViewer>(1), b = std::make_shared<FakeViewer>(2),
       c = std::make_shared<FakeViewer>(3), ref = std::make_shared<FakeViewer>(4);
  ASSERT_TRUE(s.Subscribe(a, 0).ok());
  ASSERT_TRUE(p.Subscribe(ref, 0).ok());
  FrameDecoder da(GridOf(s.Info())), db(GridOf(s.Info())), dc(GridOf(s.Info())),
      dref(GridOf(p.Info()));
  std::size_t na = 0, nb = 0, nc = 0, nref = 0;
  for (int tick = 1; tick <= 70; ++tick) {
    const auto us = static_cast<std::uint64_t>(tick) * 16667u;
    if (tick == 12) {
      ASSERT_TRUE(s.Subscribe(b, 0).ok());  // joins between keyframes
    }
    if (tick == 30) s.RequestKeyframe(a->id());  // asks again (as after a bad decode)
    if (tick == 55) {
      ASSERT_TRUE(s.Subscribe(c, 0).ok());  // joins after the second keyframe
    }
    s.live_source()->Publish(Pose(s, tick), us, us);
    p.live_source()->Publish(Pose(p, tick), us, us);
    s.Tick(static_cast<double>(tick) / 60.0, us);
    p.Tick(static_cast<double>(tick) / 60.0, us);
    SCOPED_TRACE("tick " + std::to_string(tick));
    const auto ka = DecodeNew(*a, na, da);
    ASSERT_FALSE(ka.empty());
    DecodeNew(*ref, nref, dref);
    // Every viewer of the kFromKeyframe stream sees the kPositions stream's mesh, exactly.
    ASSERT_TRUE(SameMesh(da.frame(), dref.frame()));
    if (tick == 1 || tick == 51) {
      EXPECT_EQ(ka, std::vector<PayloadKind>{PayloadKind::kKeyframe}) << "the interval keyframe";
    } else if (tick == 30) {
      EXPECT_EQ(ka, (std::vector<PayloadKind>{PayloadKind::kKeyframe, PayloadKind::kDelta}));
    } else {
      EXPECT_EQ(ka, std::vector<PayloadKind>{PayloadKind::kDelta});
    }
    if (tick >= 12) {
      const auto kb = DecodeNew(*b, nb, db);
      if (tick == 12) {
        EXPECT_EQ(kb, (std::vector<PayloadKind>{PayloadKind::kKeyframe, PayloadKind::kDelta}))
            << "the shared keyframe, then this tick's update";
      }
      ASSERT_TRUE(SameMesh(db.frame(), da.frame()));
    }
    if (tick >= 55) {
      DecodeNew(*c, nc, dc);
      ASSERT_TRUE(SameMesh(dc.frame(), da.frame()));
    }
  }
  // The late joiners got the cached keyframe message itself (one buffer for every viewer).
  EXPECT_EQ(b->frames.front().bytes, a->frames.front().bytes);
  EXPECT_EQ(s.counters().keyframes.load(), 2u) << "no keyframe encoded on demand";
}

TEST(StreamCodec, FromPreviousKeyframeOnDemandGoesToEveryViewer) {
  auto stream = Stream::Create(1, FingerSettings(DeltaFormat::kFromPrevious), "");
  ASSERT_TRUE(stream.ok());
  Stream& s = **stream;
  auto a = std::make_shared<FakeViewer>(1), b = std::make_shared<FakeViewer>(2);
  ASSERT_TRUE(s.Subscribe(a, 0).ok());
  FrameDecoder da(GridOf(s.Info())), db(GridOf(s.Info()));
  std::size_t na = 0, nb = 0;
  for (int tick = 1; tick <= 20; ++tick) {
    const auto us = static_cast<std::uint64_t>(tick) * 16667u;
    if (tick == 8) {
      ASSERT_TRUE(s.Subscribe(b, 0).ok());
    }
    s.live_source()->Publish(Pose(s, tick), us, us);
    s.Tick(static_cast<double>(tick) / 60.0, us);
    SCOPED_TRACE("tick " + std::to_string(tick));
    const auto ka = DecodeNew(*a, na, da);
    if (tick == 8) {
      EXPECT_EQ(ka, std::vector<PayloadKind>{PayloadKind::kKeyframe});
    }
    if (tick >= 8) {
      DecodeNew(*b, nb, db);
      ASSERT_TRUE(SameMesh(db.frame(), da.frame()));
    }
  }
}

}  // namespace
}  // namespace handcast

namespace handcast {
namespace {

// Issue 11: a stream's keyframes carry no NORMAL unless its codec asks for them, and the FRAME
// flag `normals` says which (every client computes them from the triangles otherwise).
TEST(StreamCodec, KeyframesCarryNormalsOnlyWhenTheCodecAsks) {
  EXPECT_FALSE(StreamSettings{}.codec.normals) << "the default";
  for (const bool normals : {false, true}) {
    SCOPED_TRACE(normals ? "normals on" : "normals off (default)");
    StreamSettings settings = FingerSettings(DeltaFormat::kFromKeyframe);
    settings.codec.normals = normals;
    auto stream = Stream::Create(1, settings, "");
    ASSERT_TRUE(stream.ok()) << stream.status().ToString();
    Stream& s = **stream;
    auto v = std::make_shared<FakeViewer>(1);
    ASSERT_TRUE(s.Subscribe(v, 0).ok());
    s.live_source()->Publish(Pose(s, 1), 16667u, 16667u);
    s.Tick(1.0 / 60.0, 16667u);
    ASSERT_EQ(v->frames.size(), 1u);
    auto view = protocol::DecodeFrameView(*v->frames[0].bytes);
    ASSERT_TRUE(view.ok()) << view.status().ToString();
    EXPECT_TRUE(view->header.keyframe);
    EXPECT_EQ(view->header.normals, normals);
    FrameDecoder dec(GridOf(s.Info()));
    auto kind = dec.DecodeFramePayload(view->payload, view->header.root);
    ASSERT_TRUE(kind.ok()) << kind.status().ToString();
    EXPECT_EQ(dec.frame().normals.size(), normals ? dec.frame().positions_m.size() : 0u);
    EXPECT_FALSE(dec.frame().positions_m.empty());
  }
}

}  // namespace
}  // namespace handcast

namespace handcast {
namespace {

// A connection with the server's own queue (net/outbound_queue.h): frames are written when the
// viewer reads, `every` ticks, and the queue picks each chained update's payload.
class QueuedViewer : public Connection {
 public:
  QueuedViewer(std::uint64_t id) : Connection(id, "test", Transport::kTcp), queue(64, 2) {}
  void SendControl(SharedBytes) override {}
  void SendFrame(OutboundFrame frame) override { queue.PushFrame(std::move(frame)); }
  void Close(std::string) override {}
  void Terminate() override {}
  // Decodes what the queue writes now; false on a decode error. Counts meshopt payloads.
  bool Read(FrameDecoder& dec) {
    while (auto item = queue.Pop()) {
      auto view = protocol::DecodeFrameView(*item->bytes);
      if (!view.ok()) return false;
      const auto payload = view->payload.subspan(view->header.root ? kFrameRootBytes : 0);
      if (!view->header.keyframe && IsMeshoptUpdate(payload)) ++meshopt;
      auto kind = dec.DecodeFramePayload(view->payload, view->header.root, view->header.sequence);
      EXPECT_TRUE(kind.ok()) << kind.status().ToString();
      if (!kind.ok()) return false;
    }
    return true;
  }
  OutboundQueue queue;
  int meshopt = 0;
};

// Viewers granted meshopt updates see exactly the mesh a Draco viewer sees, the one that reads
// every tick through chained updates, the slow one (its queue drops frames) through the
// updates against the keyframe; none is refused.
TEST(StreamCodec, MeshoptViewersSeeTheDracoViewersMeshWhetherTheySkipOrNot) {
  auto stream = Stream::Create(1, FingerSettings(DeltaFormat::kFromKeyframe), "");
  ASSERT_TRUE(stream.ok());
  Stream& s = **stream;
  auto fast = std::make_shared<QueuedViewer>(1), slow = std::make_shared<QueuedViewer>(2),
       draco = std::make_shared<QueuedViewer>(3);
  ASSERT_TRUE(s.Subscribe(fast, 0, 0, /*meshopt=*/true).ok());
  ASSERT_TRUE(s.Subscribe(slow, 0, 0, /*meshopt=*/true).ok());
  ASSERT_TRUE(s.Subscribe(draco, 0, 0, /*meshopt=*/false).ok());
  FrameDecoder df(GridOf(s.Info())), ds(GridOf(s.Info())), dd(GridOf(s.Info()));
  for (int tick = 1; tick <= 70; ++tick) {
    SCOPED_TRACE("tick " + std::to_string(tick));
    const auto us = static_cast<std::uint64_t>(tick) * 16667u;
    s.live_source()->Publish(Pose(s, tick), us, us);
    s.Tick(static_cast<double>(tick) / 60.0, us);
    ASSERT_TRUE(draco->Read(dd));
    ASSERT_TRUE(fast->Read(df));
    ASSERT_TRUE(SameMesh(df.frame(), dd.frame()));
    if (tick % 3 == 0) {
      ASSERT_TRUE(slow->Read(ds));
      ASSERT_TRUE(SameMesh(ds.frame(), dd.frame()));
    }
  }
  EXPECT_GT(fast->meshopt, 60);
  EXPECT_GT(slow->meshopt, 15);
  EXPECT_EQ(draco->meshopt, 0);
  EXPECT_GT(slow->queue.frames_dropped(), 0u);
}

}  // namespace
}  // namespace handcast
