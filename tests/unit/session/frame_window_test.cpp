// The frame window policy against made-up acknowledgements of a 60 Hz stream: a link that
// takes longer than a frame period per frame narrows the window to one; a fast link, a long
// round trip keeps W; a decoder slower than the stream narrows it too.
#include "session/frame_window.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace handcast {
namespace {

constexpr double kPeriodUs = 1e6 / 60.0;

struct Path {
  double transfer_us = 500;  // one frame's time on the link
  double rtt_us = 200;
  double decode_us = 2000;
  double wake_us = 0;  // when set: the viewer reads only every wake_us (a starved process)
};

// Acks of `frames` frames through `path` under the policy's own window: a frame is sent when the
// window has room (newest wins), and with two in flight on a busy link the second waits behind
// the first. Returns the window at the end and counts the changes.
std::size_t Drive(FrameWindowPolicy& p, const Path& path, int frames, int* changes = nullptr,
                  bool rtt_known = true) {
  const std::optional<std::uint64_t> rtt =
      rtt_known ? std::optional<std::uint64_t>(static_cast<std::uint64_t>(path.rtt_us))
                : std::nullopt;
  double link_free = 0.0, decoder_free = 0.0;
  std::vector<std::pair<double, AckSample>> pending;
  std::vector<double> in_flight_done;  // when the frames in flight are acknowledged
  std::uint64_t sequence = 0;
  for (int tick = 0; tick < frames; ++tick) {
    const double t = tick * kPeriodUs;
    ++sequence;
    std::sort(pending.begin(), pending.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    while (!pending.empty() && pending.front().first <= t) {
      AckSample a = pending.front().second;
      a.now_us = static_cast<std::uint64_t>(pending.front().first);
      pending.erase(pending.begin());
      const std::size_t before = p.window();
      if (p.OnAck(a, rtt) && p.window() != before && changes) ++*changes;
    }
    std::erase_if(in_flight_done, [&](double done) { return done <= t; });
    if (in_flight_done.size() >= p.window()) continue;  // this tick's frame waits: skipped
    const double start = std::max(t, link_free);
    link_free = start + path.transfer_us;
    const double arrive = link_free + path.rtt_us / 2;
    const double read = path.wake_us > 0 ? std::ceil(arrive / path.wake_us) * path.wake_us : arrive;
    const double decoded = std::max(read, decoder_free) + path.decode_us;
    decoder_free = decoded;
    const double acked = decoded + path.rtt_us / 2;
    AckSample a;
    a.sequence = sequence;
    a.bytes = 40000;
    a.decode_us = static_cast<std::uint32_t>(path.decode_us);
    a.send_us = static_cast<std::uint64_t>(t) + 1;
    pending.push_back({acked, a});
    in_flight_done.push_back(acked);
  }
  return p.window();
}

TEST(FrameWindowPolicy, AThinLinkGetsOneFrameInFlight) {
  FrameWindowPolicy p(2);
  int changes = 0;
  // 40 KB on 3 Mbit/s: 107 ms a frame.
  EXPECT_EQ(Drive(p, {107'000, 200, 5000}, 600, &changes), 1u);
  EXPECT_EQ(changes, 1);                                 // and stays there
  EXPECT_NEAR(static_cast<double>(p.lead()), 7.0, 1.0);  // 107 ms: seven frame periods
}

TEST(FrameWindowPolicy, AFastLinkKeepsTheWindow) {
  FrameWindowPolicy p(2);
  int changes = 0;
  EXPECT_EQ(Drive(p, {300, 100, 2000}, 600, &changes), 2u);
  EXPECT_EQ(changes, 0);
}

TEST(FrameWindowPolicy, ALinkThatCarriesTheRateKeepsTheWindow) {
  // 40 KB on 30 Mbit/s: 11 ms a frame, inside the 16.7 ms period: frames do not queue, and one
  // at a time would leave too little room (11 + 5 ms of decoding a cycle).
  FrameWindowPolicy p(2);
  int changes = 0;
  EXPECT_EQ(Drive(p, {11'000, 200, 5000}, 600, &changes), 2u);
  EXPECT_EQ(changes, 0);
}

TEST(FrameWindowPolicy, ALongRoundTripKeepsTheWindow) {
  // 10 ms of transfer, 60 ms round trip: one at a time would halve the frame rate.
  FrameWindowPolicy p(2);
  EXPECT_EQ(Drive(p, {10'000, 60'000, 3000}, 600), 2u);
}

TEST(FrameWindowPolicy, ASlowDecoderGetsOneFrameInFlight) {
  // 200 ms a frame to decode on a fast link: a second frame would wait for the decoder.
  FrameWindowPolicy p(2);
  int changes = 0;
  EXPECT_EQ(Drive(p, {200, 100, 200'000}, 600, &changes), 1u);
  EXPECT_EQ(changes, 1);
  EXPECT_NEAR(static_cast<double>(p.lead()), 12.0, 1.0);  // 200 ms: twelve frame periods
}

TEST(FrameWindowPolicy, ADecoderThatKeepsUpKeepsTheWindow) {
  FrameWindowPolicy p(2);
  EXPECT_EQ(Drive(p, {200, 100, 12'000}, 600), 2u);
}

TEST(FrameWindowPolicy, ANarrowingThatCostsFramesIsUndoneAndNotRetriedSoon) {
  // A viewer that reads every 80 ms (a busy host): two frames in flight give it twice the frames
  // one does. Narrowed (its delay looks like a slow link), undone, retried only after 10 s.
  FrameWindowPolicy p(2);
  int changes = 0;
  EXPECT_EQ(Drive(p, {500, 200, 500, 80'000}, 60 * 15, &changes), 2u);
  EXPECT_GE(changes, 2);
  EXPECT_LE(changes, 4);  // at most one retry in 15 s
}

TEST(FrameWindowPolicy, WidensAgainWhenTheLinkRecovers) {
  FrameWindowPolicy p(2);
  ASSERT_EQ(Drive(p, {107'000, 200, 5000}, 600), 1u);
  EXPECT_EQ(Drive(p, {1'000, 200, 2000}, 600), 2u);
}

TEST(FrameWindowPolicy, NoRoundTripMeasuredNoChange) {
  FrameWindowPolicy p(2);
  EXPECT_EQ(Drive(p, {107'000, 200, 5000}, 600, nullptr, false), 2u);
}

TEST(FrameWindowPolicy, OldOrUntimedAcksAreNoSample) {
  FrameWindowPolicy p(2);
  AckSample a;
  a.send_us = 0;  // not echoed
  for (std::uint64_t s = 1; s <= 20; ++s) {
    a.sequence = s;
    a.now_us = s * 200'000;
    EXPECT_FALSE(p.OnAck(a, 100));
  }
  a.send_us = 1;
  a.sequence = 3;  // older than one seen
  a.now_us = 10'000'000;
  EXPECT_FALSE(p.OnAck(a, 100));
  EXPECT_EQ(p.window(), 2u);
}

// Sparse acks: acks of a 60 Hz stream, `delay_us` after each send, one every `every` frames.
std::optional<FrameWindow> AckAt(FrameWindowPolicy& p, std::uint64_t sequence, double delay_us,
                                 std::uint32_t frames = 1, std::uint32_t bytes = 12000) {
  AckSample a;
  a.sequence = sequence;
  a.bytes = bytes;
  a.decode_us = 300;
  a.send_us = static_cast<std::uint64_t>(static_cast<double>(sequence) * kPeriodUs);
  a.now_us = a.send_us + static_cast<std::uint64_t>(delay_us);
  a.frames = frames;
  return p.OnAck(a, std::uint64_t{100});
}

TEST(FrameWindowPolicy, AViewerFarAheadAcksOneFrameAWindowAndComesBackWhenLate) {
  FrameWindowPolicy p(2, /*sparse=*/true);
  std::uint64_t seq = 1;
  std::optional<FrameWindow> changed;
  for (int i = 0; i < 8 && !changed; ++i) changed = AckAt(p, seq++, 2000);  // 2 ms: far ahead
  ASSERT_TRUE(changed);
  EXPECT_EQ(*changed, (FrameWindow{5, 0, false}));  // 12 KB frames: five fit 64 KB
  // Acks of one frame in four keep it so.
  for (int i = 0; i < 40; ++i, seq += 4) EXPECT_FALSE(AckAt(p, seq, 3000, 4));
  EXPECT_FALSE(p.ack_every_frame());
  // One ack 1.5 frame periods late (a keyframe's fan-out) changes nothing, nor do acks just
  // over a period (a busy viewer's loop); two late in a row put it back to every frame and the
  // window W; so does one four periods late.
  EXPECT_FALSE(AckAt(p, seq, 1.6 * kPeriodUs, 4));
  EXPECT_FALSE(AckAt(p, seq += 4, 3000, 4));
  EXPECT_FALSE(AckAt(p, seq += 4, 1.2 * kPeriodUs, 4));
  EXPECT_FALSE(AckAt(p, seq += 4, 1.3 * kPeriodUs, 4));
  EXPECT_FALSE(AckAt(p, seq += 4, 1.6 * kPeriodUs, 4));
  changed = AckAt(p, seq += 4, 1.7 * kPeriodUs, 4);
  ASSERT_TRUE(changed);
  EXPECT_EQ(*changed, (FrameWindow{2, 0, true}));
  for (int i = 0; i < 8; ++i) AckAt(p, ++seq, 2000);
  ASSERT_FALSE(p.ack_every_frame());
  changed = AckAt(p, seq += 4, 4.5 * kPeriodUs, 4);
  ASSERT_TRUE(changed);
  EXPECT_TRUE(changed->ack_every_frame);
  // A change of level judges it again from every frame's ack.
  for (int i = 0; i < 8; ++i) AckAt(p, ++seq, 2000);
  EXPECT_FALSE(p.ack_every_frame());
  p.Restart();
  EXPECT_TRUE(p.ack_every_frame());
  EXPECT_EQ(p.window(), 2u);
}

TEST(FrameWindowPolicy, WithoutSparseAcksOrWithSlowAcksEveryFrameIsAsked) {
  FrameWindowPolicy plain(2);
  for (std::uint64_t s = 1; s <= 60; ++s) EXPECT_FALSE(AckAt(plain, s, 2000));
  EXPECT_TRUE(plain.ack_every_frame());
  // A viewer whose acks take a whole period keeps up but is not far ahead: its next frame is
  // written before it has consumed the last.
  FrameWindowPolicy near(2, true);
  for (std::uint64_t s = 1; s <= 60; ++s) AckAt(near, s, 1.05 * kPeriodUs);
  EXPECT_TRUE(near.ack_every_frame());
  EXPECT_EQ(near.window(), 2u);
  // Nor is one with frames so large that four of them would hold a falling link (20 KB each:
  // 80 KB), however fast its acks.
  FrameWindowPolicy large(2, true);
  for (std::uint64_t s = 1; s <= 60; ++s) AckAt(large, s, 2000, 1, 20'000);
  EXPECT_TRUE(large.ack_every_frame());
}

TEST(FrameWindowPolicy, AViewerWhoseLoopDelaysItsAcksIsStillFarAhead) {
  // A load tester or busy browser serving many sockets acks 10 ms after the send, though its
  // link and decoder are idle: each frame is still consumed before the next is written.
  FrameWindowPolicy p(2, true);
  std::optional<FrameWindow> changed;
  for (std::uint64_t s = 1; s <= 8 && !changed; ++s) changed = AckAt(p, s, 10'000);
  ASSERT_TRUE(changed);
  EXPECT_FALSE(changed->ack_every_frame);
  // The window holds 64 KB of frames: 16 KB frames get 4, small ones at most 8.
  FrameWindowPolicy cap(2, true);
  for (std::uint64_t s = 1; s <= 8; ++s) AckAt(cap, s, 2000, 1, 16 * 1024);
  EXPECT_FALSE(cap.ack_every_frame());
  EXPECT_EQ(cap.window(), 4u);
  FrameWindowPolicy level1(2, true);
  for (std::uint64_t s = 1; s <= 8; ++s) AckAt(level1, s, 2000, 1, 7500);
  EXPECT_EQ(level1.window(), 8u);
  FrameWindowPolicy tiny(2, true);
  for (std::uint64_t s = 1; s <= 8; ++s) AckAt(tiny, s, 2000, 1, 300);
  EXPECT_EQ(tiny.window(), FrameWindowPolicy::kMostFastWindow);
}

}  // namespace
}  // namespace handcast
