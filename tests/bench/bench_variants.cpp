// Per-subscription variants (issue 11): one Stream::Tick of the WebXR hand at level 2 (geometry
// and encoding, the server's own tick, with in-memory viewers), with
//   default          one viewer of the default variant (wrinkles on),
//   no_wrinkles      one viewer of the variant without wrinkles,
//   both_variants    one viewer of each: skin and subdivide once, the wrinkles on one copy,
//   two_streams      the pairing it replaced: a stream with wrinkles and a second stream
//                    configured without them, one viewer each (two ticks).
// Poses alternate between two curls so every tick is a fresh sample (an update; a keyframe every
// 120 ticks as in the server's default). The ratio both_variants / default is the figure.
#include <benchmark/benchmark.h>

#include <glm/trigonometric.hpp>
#include <memory>
#include <string>
#include <vector>

#include "stream/stream.h"

namespace handcast {
namespace {

class NullViewer : public Connection {
 public:
  explicit NullViewer(std::uint64_t id) : Connection(id, "bench", Transport::kTcp) {}
  void SendControl(SharedBytes) override {}
  void SendFrame(OutboundFrame frame) override { benchmark::DoNotOptimize(frame.bytes.get()); }
  void Close(std::string) override {}
  void Terminate() override {}
};

StreamSettings Hand(const std::string& name, bool wrinkles) {
  StreamSettings s;
  s.name = name;
  s.rig = std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json";
  s.lod_levels = {2};
  s.live = true;
  s.wrinkles = wrinkles;
  return s;
}

JointSample Curl(const Rig& rig, float deg) {
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  for (int j = 0; j < rig.skeleton.joint_count(); ++j)
    if (rig.skeleton.names[static_cast<std::size_t>(j)].find("phalanx") != std::string::npos)
      s.angles_rad[static_cast<std::size_t>(j)].x = glm::radians(deg);
  return s;
}

enum class Watch { kDefault, kNoWrinkles, kBoth, kTwoStreams };

void Tick(benchmark::State& state, Watch watch) {
  auto a = Stream::Create(1, Hand("hand", true), "");
  auto b = Stream::Create(2, Hand("hand-plain", false), "");
  if (!a.ok() || !b.ok()) return state.SkipWithError("WebXR hand not installed (scripts/setup.sh)");
  Stream& s = **a;
  Stream& plain = **b;
  auto v1 = std::make_shared<NullViewer>(1), v2 = std::make_shared<NullViewer>(2);
  if (watch == Watch::kDefault || watch == Watch::kBoth || watch == Watch::kTwoStreams)
    (void)s.Subscribe(v1, 0);
  if (watch == Watch::kNoWrinkles || watch == Watch::kBoth)
    (void)s.Subscribe(v2, 0, protocol::kOptionNoWrinkles);
  if (watch == Watch::kTwoStreams) (void)plain.Subscribe(v2, 0);
  const JointSample c60 = Curl(s.rig(), 60.0f), c75 = Curl(s.rig(), 75.0f);
  std::uint64_t tick = 0;
  for (auto _ : state) {
    ++tick;
    const auto us = tick * 16667u;
    const JointSample& pose = tick % 2 ? c60 : c75;
    s.live_source()->Publish(pose, us, us);
    s.Tick(static_cast<double>(tick) / 60.0, us);
    if (watch == Watch::kTwoStreams) {
      plain.live_source()->Publish(pose, us, us);
      plain.Tick(static_cast<double>(tick) / 60.0, us);
    }
  }
  const double n = static_cast<double>(state.iterations());
  const auto& c = s.counters();
  const auto& p = plain.counters();
  state.counters["frames_per_tick"] =
      static_cast<double>(c.frames_encoded.load() + p.frames_encoded.load()) / n;
  state.counters["pipeline_us"] =
      static_cast<double>(c.pipeline_us_total.load() + p.pipeline_us_total.load()) / n;
  state.counters["encode_us"] =
      static_cast<double>(c.encode_us_total.load() + p.encode_us_total.load()) / n;
}

BENCHMARK_CAPTURE(Tick, hand_level2_default, Watch::kDefault)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Tick, hand_level2_no_wrinkles, Watch::kNoWrinkles)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Tick, hand_level2_both_variants, Watch::kBoth)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Tick, hand_level2_two_streams, Watch::kTwoStreams)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace handcast

BENCHMARK_MAIN();
