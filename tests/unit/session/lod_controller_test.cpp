// The adaptive level of detail against a simulated viewer: a link of a given rate (frames sent
// back to back while it is busy; a tick that finds it busy is skipped, newest wins) and a
// decoder of a given speed, acknowledging every frame it gets, at the hand's three levels.
#include "session/lod_controller.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>

namespace handcast {
namespace {

const std::vector<std::uint32_t> kVertices = {1360, 4630, 18514};
const std::uint32_t kBytes[] = {4600, 12400, 41000};  // per frame at each level

struct Viewer {
  std::function<double(double t_s)> link_bps;  // the link's rate at time t
  double decode_us_per_vertex = 0.02;
  // When set, the time to send `bytes` starting at t (else bytes at link_bps(t)).
  std::function<double(double t_s, double bytes)> transmit_s = nullptr;
  int keyframe_every = 0;  // when set, every n-th frame is a keyframe of 3× the bytes
};

struct SimRun {
  std::vector<int> level_at_second;  // the level at the end of each second
  std::vector<LodChange> changes;
  std::vector<double> change_times_s;
};

// `seconds` of a 60 Hz stream through `viewer`, starting at t = 0.
SimRun Simulate(LodController& c, const Viewer& viewer, double seconds) {
  SimRun run;
  const double period = 1.0 / 60.0;
  double link_free = 0.0;
  std::uint64_t sequence = 0;
  struct Pending {
    double at;
    AckSample ack;
  };
  std::vector<Pending> pending;
  for (double t = 0.0; t < seconds; t += period) {
    ++sequence;
    // Acks that came back before this tick, in order.
    std::sort(pending.begin(), pending.end(),
              [](const Pending& a, const Pending& b) { return a.at < b.at; });
    while (!pending.empty() && pending.front().at <= t) {
      AckSample ack = pending.front().ack;
      ack.now_us = static_cast<std::uint64_t>(pending.front().at * 1e6);
      pending.erase(pending.begin());
      if (auto change = c.OnAck(ack)) {
        run.changes.push_back(*change);
        run.change_times_s.push_back(t);
      }
    }
    if (link_free > t + period) continue;  // still sending: this tick's frame is skipped
    const int lod = c.level();
    const bool keyframe = viewer.keyframe_every > 0 && sequence % viewer.keyframe_every == 0;
    const std::uint32_t bytes = kBytes[lod] * (keyframe ? 3 : 1);
    const double send = std::max(t, link_free);
    const double tx =
        viewer.transmit_s ? viewer.transmit_s(send, bytes) : bytes * 8.0 / viewer.link_bps(t);
    link_free = send + tx;
    const double decode_s = viewer.decode_us_per_vertex * kVertices[lod] * 1e-6;
    AckSample ack;
    ack.sequence = sequence;
    ack.lod = lod;
    ack.bytes = bytes;
    ack.decode_us = static_cast<std::uint32_t>(decode_s * 1e6);
    ack.send_us = static_cast<std::uint64_t>(send * 1e6) + 1;
    pending.push_back({send + tx + decode_s + 0.0002, ack});
    if (static_cast<int>((t + period) / 1.0) > static_cast<int>(t / 1.0))
      run.level_at_second.push_back(c.level());
  }
  return run;
}

TEST(LodController, ClimbsToTheTopOnAFastLinkAndStays) {
  LodController c(kVertices, 255);
  EXPECT_EQ(c.level(), 0);
  EXPECT_EQ(c.highest(), 2);
  const SimRun run = Simulate(c, {[](double) { return 1e9; }}, 20.0);
  ASSERT_EQ(run.changes.size(), 2u);
  EXPECT_EQ(run.changes[0].lod, 1);
  EXPECT_EQ(run.changes[1].lod, 2);
  EXPECT_LE(run.change_times_s[1], 10.0);  // the goal: level 2 within 10 s
  EXPECT_EQ(c.level(), 2);
  EXPECT_FALSE(run.changes[1].reason.empty());
}

TEST(LodController, StaysAtWhatAThinLinkCarries) {
  // 3 Mbit/s carries level 0 (4.6 KB × 60 = 2.2 Mbit/s) but not level 1 (6 Mbit/s).
  LodController c(kVertices, 255);
  const SimRun run = Simulate(c, {[](double) { return 3e6; }}, 30.0);
  EXPECT_TRUE(run.changes.empty()) << run.changes.front().reason;
  EXPECT_EQ(c.level(), 0);
}

TEST(LodController, StepsDownFastWhenTheLinkDrops) {
  // 30 Mbit/s, then 3 Mbit/s from t = 12 s.
  LodController c(kVertices, 255);
  const SimRun run = Simulate(c, {[](double t) { return t < 12.0 ? 30e6 : 3e6; }}, 20.0);
  ASSERT_GE(run.level_at_second.size(), 19u);
  EXPECT_EQ(run.level_at_second[11], 2);  // climbed while the link was wide
  // Down to level 0 within 3 s of the drop, and held there.
  EXPECT_EQ(run.level_at_second[14], 0);
  EXPECT_EQ(c.level(), 0);
  const auto down = std::find_if(run.changes.begin(), run.changes.end(),
                                 [](const LodChange& ch) { return ch.lod < ch.previous; });
  ASSERT_NE(down, run.changes.end());
  EXPECT_NE(down->reason.find("frames/s"), std::string::npos) << down->reason;
}

TEST(LodController, ASlowDecoderGetsTheLevelItKeepsUpWith) {
  // A decoder at 10 µs per vertex: level 2 takes 185 ms (5 frames/s), level 1 46 ms (21/s),
  // level 0 14 ms (60/s fits): it settles at 0, and never probes level 1 (its decode would not
  // fit 60 frames/s).
  LodController c(kVertices, 2);
  Viewer slow{[](double) { return 1e9; }, 10.0};
  const SimRun run = Simulate(c, slow, 20.0);
  EXPECT_EQ(c.level(), 0);
  EXPECT_TRUE(run.changes.empty());
}

TEST(LodController, HonoursTheHighestLevelAsked) {
  LodController c(kVertices, 1);
  Simulate(c, {[](double) { return 1e9; }}, 20.0);
  EXPECT_EQ(c.level(), 1);
}

TEST(LodController, AFailedProbeDoublesTheWait) {
  // A token-bucket link (as tc's tbf): 3 Mbit/s sustained, but a 60 KB bucket that a light
  // stream keeps full, so level 0's frames pass at the line rate (50 Mbit/s) and level 1 looks
  // affordable; once level 1 drains the bucket it gets 3 Mbit/s. Every step up is undone, and
  // the steps up come further and further apart.
  LodController c(kVertices, 255);
  double tokens = 60'000, last = 0.0;
  Viewer tbf{nullptr, 0.02, [&](double t, double bytes) {
               if (t > last) tokens = std::min(60'000.0, tokens + (t - last) * 3e6 / 8);
               if (tokens >= bytes) {  // from the bucket, at the line rate
                 tokens -= bytes;
                 last = t;
                 return bytes * 8 / 50e6;
               }
               const double wait = (bytes - tokens) * 8 / 3e6;  // at the sustained rate
               tokens = 0;
               last = t + wait;
               return wait;
             }};
  const SimRun run = Simulate(c, tbf, 60.0);
  std::vector<double> ups;
  for (std::size_t i = 0; i < run.changes.size(); ++i)
    if (run.changes[i].lod > run.changes[i].previous) ups.push_back(run.change_times_s[i]);
  ASSERT_GE(ups.size(), 3u);
  for (std::size_t i = 2; i < ups.size(); ++i)
    EXPECT_GT(ups[i] - ups[i - 1], ups[i - 1] - ups[i - 2]) << "probe " << i;
  EXPECT_LE(ups.size(), 6u);  // 2, 4, 8, 16, 32 s apart: a handful in a minute
  EXPECT_EQ(c.level(), 0);
}

// A token bucket (tc tbf) with the thin-link test's 4 KB burst: level 0's updates pass at the
// line rate, but its keyframes (every 2 s, 14 KB) show the sustained 3 Mbit/s, which does not
// carry level 1: no probe at all. On 30 Mbit/s the same keyframes show room: it climbs.
Viewer TokenBucket(double rate_bps, double burst_bytes, double* tokens, double* last) {
  *tokens = burst_bytes;
  return {nullptr, 0.02,
          [=](double t, double bytes) {
            if (t > *last) *tokens = std::min(burst_bytes, *tokens + (t - *last) * rate_bps / 8);
            const double from_bucket = std::min(*tokens, bytes);
            const double wait = (bytes - from_bucket) * 8 / rate_bps;
            *tokens -= from_bucket;
            *last = t + wait;
            return from_bucket * 8 / 1e9 + wait;
          },
          120};
}

TEST(LodController, KeyframesShowABurstyThinLinkForWhatItIs) {
  double tokens = 0, last = 0;
  LodController c(kVertices, 255);
  const SimRun run = Simulate(c, TokenBucket(3e6, 4096, &tokens, &last), 40.0);
  EXPECT_TRUE(run.changes.empty()) << run.changes.front().reason;
  EXPECT_EQ(c.level(), 0);
  double tokens30 = 0, last30 = 0;
  LodController fast(kVertices, 255);
  const SimRun climb = Simulate(fast, TokenBucket(30e6, 4096, &tokens30, &last30), 20.0);
  EXPECT_EQ(fast.level(), 2);
  ASSERT_FALSE(climb.change_times_s.empty());
  EXPECT_LT(climb.change_times_s.back(), 10.0);
}

TEST(LodController, LateAcksInARowStepDownBeforeTheWindowEnds) {
  // At level 2 on 30 Mbit/s, then 1 Mbit/s: level 2's frames take 330 ms each; three late acks
  // are enough, well before a window of 0.5 s with six frames could fill.
  LodController c(kVertices, 255);
  const SimRun run = Simulate(c, {[](double t) { return t < 10.0 ? 30e6 : 1e6; }}, 14.0);
  const auto down = std::find_if(run.changes.begin(), run.changes.end(),
                                 [](const LodChange& ch) { return ch.lod < ch.previous; });
  ASSERT_NE(down, run.changes.end());
  const double at = run.change_times_s[static_cast<std::size_t>(down - run.changes.begin())];
  EXPECT_LT(at, 11.5);
  EXPECT_EQ(down->lod, 0);
  EXPECT_NE(down->reason.find("acknowledged"), std::string::npos) << down->reason;
}

TEST(LodController, AcksOfAnotherLevelOrOlderFramesAreIgnored) {
  LodController c(kVertices, 255);
  AckSample ack;
  ack.lod = 1;  // not the current level (0)
  for (int i = 1; i < 200; ++i) {
    ack.sequence = static_cast<std::uint64_t>(i);
    ack.now_us = static_cast<std::uint64_t>(i) * 16'667;
    EXPECT_FALSE(c.OnAck(ack));
  }
  EXPECT_EQ(c.level(), 0);
  // The same sequence again and again is one frame, not a full delivery.
  ack.lod = 0;
  ack.sequence = 5;
  for (int i = 0; i < 200; ++i) {
    ack.now_us = 4'000'000 + static_cast<std::uint64_t>(i) * 16'667;
    EXPECT_FALSE(c.OnAck(ack));
  }
}

}  // namespace
}  // namespace handcast
