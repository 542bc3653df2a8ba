// Frame encoding for the WebXR hand at levels 0–2: every candidate payload, its bytes per frame
// and per vertex, and the median encode and decode time, beside a memcpy of the raw positions
// in the same run (the baseline the ratios in docs/performance.md use).
//
// The hand moves: a 60-frame loop (1 s at 60 Hz) curling every phalanx 45° ± 35°, so the
// frame-to-frame formats see real motion, about 3.7° per frame at its fastest. The quantisation
// box is the one a stream would use: a cube about the wrist (the rig's root) whose half-side is
// the largest rest distance from it plus 1 cm (every pose of the fingers and the wrist fits).
//
// Counters: bytes_per_frame, bytes_per_vertex, encode_us and decode_us (medians over the
// iterations; encode_cpu_us is the encode's thread CPU time, steadier on a loaded machine),
// allocs_per_encode and alloc_kb_per_encode (Draco's heap traffic inside one encode: our side
// allocates nothing once warm). The benchmark's own time is the encode time.
#include <benchmark/benchmark.h>
#include <malloc.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <map>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "codec/frame_decoder.h"
#include "codec/frame_encoder.h"
#include "deform/deform_plan.h"
#include "deform/rig_setup.h"
#include "rig/rig_config.h"

// Heap traffic, counted only while `g_count` is set (around one encode).
namespace {
std::atomic<bool> g_count{false};
std::atomic<long> g_allocs{0}, g_alloc_bytes{0};
}  // namespace

void* operator new(std::size_t size) {
  if (g_count.load(std::memory_order_relaxed)) {
    g_allocs.fetch_add(1, std::memory_order_relaxed);
    g_alloc_bytes.fetch_add(static_cast<long>(size), std::memory_order_relaxed);
  }
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace handcast {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kLoopFrames = 60;

struct Motion {
  std::unique_ptr<DeformPlan> plan;
  std::vector<std::vector<glm::vec3>> positions, normals;
  std::vector<std::vector<float>> compression;
  QuantizationBox box;
  bool ok = false;
};

const Motion& HandMotion(int level) {
  static std::map<int, Motion> cache;
  if (auto it = cache.find(level); it != cache.end()) return it->second;
  Motion& m = cache[level];
  auto rig = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
  if (!rig.ok()) return m;
  static std::vector<std::unique_ptr<LoadedRig>> keep;  // the plan points into the rig
  keep.push_back(std::make_unique<LoadedRig>(std::move(rig).value()));
  const LoadedRig& r = *keep.back();
  auto stages = ReadRigStageConfig(r.config);
  if (!stages.ok()) return m;
  auto weights = ResolveSkinWeights(r.rig, r.rig.default_weights, stages->heat, "");
  if (!weights.ok()) return m;
  DeformOptions o;
  o.subdiv_level = level;
  o.wrinkles = stages->curves.has_value();
  o.wrinkle = stages->wrinkle;
  o.stretch_map = true;
  auto plan = DeformPlan::Create(r.rig, *weights, stages->curves ? &*stages->curves : nullptr, o);
  if (!plan.ok()) return m;
  m.plan = std::move(plan).value();
  DeformFrame f = DeformFrame::For(*m.plan);
  const Skeleton& sk = r.rig.skeleton;
  for (int k = 0; k < kLoopFrames; ++k) {
    JointSample s = JointSample::Bind(sk.joint_count());
    const float deg =
        45.0f + 35.0f * std::sin(2.0f * 3.14159265f * static_cast<float>(k) / kLoopFrames);
    for (int j = 0; j < sk.joint_count(); ++j)
      if (sk.names[static_cast<std::size_t>(j)].find("phalanx") != std::string::npos)
        s.angles_rad[static_cast<std::size_t>(j)].x = glm::radians(deg);
    if (!RunDeform(*m.plan, s, f).ok()) return m;
    m.positions.push_back(f.out_positions_m);
    m.normals.push_back(f.out_normals);
    m.compression.push_back(f.out_compression);
  }
  int root = 0;
  for (int j = 0; j < sk.joint_count(); ++j)
    if (sk.parents[static_cast<std::size_t>(j)] < 0) root = j;
  const glm::vec3 wrist(sk.bind_world[static_cast<std::size_t>(root)][3]);
  float reach = 0.0f;
  for (const glm::vec3& p : r.rig.mesh.positions_m)
    reach = std::max(reach, glm::distance(p, wrist));
  m.box = QuantizationBoxForReach(wrist, reach + 0.01f).value();
  m.ok = true;
  return m;
}

// This thread's CPU time in µs: on a shared, loaded machine it moves far less than the wall
// clock (time spent waiting for a core is not counted).
double ThreadCpuUs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

void Report(benchmark::State& state, std::size_t vertices, double bytes,
            const std::vector<double>& enc, const std::vector<double>& dec, long allocs,
            long alloc_bytes, long encodes, const std::vector<double>& enc_cpu = {}) {
  const double n = static_cast<double>(vertices);
  state.counters["encode_cpu_us"] = Median(enc_cpu.empty() ? enc : enc_cpu);
  state.counters["vertices"] = n;
  state.counters["bytes_per_frame"] = bytes;
  state.counters["bytes_per_vertex"] = bytes / n;
  state.counters["encode_us"] = Median(enc);
  state.counters["decode_us"] = Median(dec);
  // Every run sets every counter (the CSV reporter wants one set of columns).
  const double e = encodes > 0 ? static_cast<double>(encodes) : 1.0;
  state.counters["allocs_per_encode"] = static_cast<double>(allocs) / e;
  state.counters["alloc_kb_per_encode"] = static_cast<double>(alloc_bytes) / 1024.0 / e;
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(vertices));
}

// Baseline: copying one frame's raw float positions.
void Memcpy(benchmark::State& state, int level) {
  const Motion& m = HandMotion(level);
  if (!m.ok) return state.SkipWithError("WebXR hand not installed (scripts/setup.sh)");
  const std::size_t bytes = m.positions[0].size() * sizeof(glm::vec3);
  std::vector<char> out(bytes);
  std::vector<double> enc;
  int k = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    std::memcpy(out.data(), m.positions[static_cast<std::size_t>(k)].data(), bytes);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
    const double us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
    state.SetIterationTime(us * 1e-6);
    enc.push_back(us);
    k = (k + 1) % kLoopFrames;
  }
  Report(state, m.positions[0].size(), static_cast<double>(bytes), enc, enc, 0, 0, 0);
}

// A keyframe every frame (the naive baseline, and the keyframe's own cost).
void Keyframe(benchmark::State& state, int level, KeyframeMethod method, int speed, bool normals,
              bool compression = false, int normal_bits = 10) {
  const Motion& m = HandMotion(level);
  if (!m.ok) return state.SkipWithError("WebXR hand not installed (scripts/setup.sh)");
  FrameCodecOptions o;
  o.box = m.box;
  o.normals = normals;
  o.normal_bits = normal_bits;
  o.compression = compression;
  o.keyframe_method = method;
  o.keyframe_speed = speed;
  auto enc = FrameEncoder::Create(o, m.plan->output_indices(), m.plan->output_vertex_count());
  if (!enc.ok()) return state.SkipWithError(enc.status().ToString().c_str());
  std::vector<std::uint8_t> bytes;
  std::vector<double> enc_us, dec_us, enc_cpu;
  double total_bytes = 0;
  long allocs = 0, alloc_bytes = 0, encodes = 0;
  FrameDecoder decoder(o);
  int k = 0;
  for (auto _ : state) {
    const auto f = static_cast<std::size_t>(k);
    g_allocs = 0, g_alloc_bytes = 0;
    g_count = true;
    const double c0 = ThreadCpuUs();
    const auto t0 = Clock::now();
    const Status s = enc->EncodeKeyframe(
        m.positions[f], normals ? std::span(m.normals[f]) : std::span<const glm::vec3>(),
        compression ? std::span(m.compression[f]) : std::span<const float>(), bytes);
    const auto t1 = Clock::now();
    enc_cpu.push_back(ThreadCpuUs() - c0);
    g_count = false;
    if (!s.ok()) return state.SkipWithError(s.ToString().c_str());
    allocs += g_allocs, alloc_bytes += g_alloc_bytes, ++encodes;
    const double us = std::chrono::duration<double, std::micro>(t1 - t0).count();
    state.SetIterationTime(us * 1e-6);
    enc_us.push_back(us);
    total_bytes += static_cast<double>(bytes.size());
    const auto t2 = Clock::now();
    if (!decoder.Decode(bytes).ok()) return state.SkipWithError("decode failed");
    dec_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t2).count());
    k = (k + 1) % kLoopFrames;
  }
  Report(state, m.plan->output_vertex_count(), total_bytes / static_cast<double>(enc_us.size()),
         enc_us, dec_us, allocs, alloc_bytes, encodes, enc_cpu);
}

// Delta frames between keyframes, one every `interval` frames (keyframes not counted here).
// `meshopt`: meshopt updates instead of Draco's (`format` then only sets the encoder's Draco
// format, unused here); `meshopt_both` false times the chained update (against the frame before)
// and decodes it; true times both payloads a stream makes when a viewer skipped a frame (the
// chained one, then EncodeLastDeltaFromKeyframe) and counts and decodes the second.
void Delta(benchmark::State& state, int level, DeltaFormat format, int speed, bool prediction,
           bool compression, int interval, bool meshopt = false, bool meshopt_both = false) {
  const Motion& m = HandMotion(level);
  if (!m.ok) return state.SkipWithError("WebXR hand not installed (scripts/setup.sh)");
  FrameCodecOptions o;
  o.box = m.box;
  o.compression = compression;
  o.delta_format = format;
  o.delta_speed = speed;
  o.delta_prediction = prediction;
  o.meshopt_updates = meshopt;
  auto enc = FrameEncoder::Create(o, m.plan->output_indices(), m.plan->output_vertex_count());
  if (!enc.ok()) return state.SkipWithError(enc.status().ToString().c_str());
  std::vector<std::uint8_t> bytes;
  std::vector<double> enc_us, dec_us, enc_cpu;
  double total_bytes = 0;
  long allocs = 0, alloc_bytes = 0, encodes = 0;
  FrameDecoder decoder(o);
  auto comp = [&](std::size_t f) {
    return compression ? std::span<const float>(m.compression[f]) : std::span<const float>();
  };
  int k = 0, since_key = 0;
  std::uint64_t sequence = 0;
  std::vector<std::uint8_t> from_key;
  for (auto _ : state) {
    const auto f = static_cast<std::size_t>(k);
    ++sequence;
    if (since_key == 0) {  // a keyframe (not timed): the reference of what follows
      if (!enc->EncodeKeyframe(m.positions[f], m.normals[f], comp(f), bytes, sequence).ok() ||
          !decoder.Decode(bytes, sequence).ok())
        return state.SkipWithError("keyframe failed");
      state.SetIterationTime(0.0);
      k = (k + 1) % kLoopFrames;
      since_key = 1;
      continue;
    }
    g_allocs = 0, g_alloc_bytes = 0;
    g_count = true;
    const double c0 = ThreadCpuUs();
    const auto t0 = Clock::now();
    Status s = meshopt ? enc->EncodeMeshoptUpdate(m.positions[f], comp(f), bytes, sequence)
                       : enc->EncodeDelta(m.positions[f], comp(f), bytes);
    if (s.ok() && meshopt_both) {
      s = enc->LastMeshoptFromKeyframe().Write(from_key);
      std::swap(bytes, from_key);
    }
    const auto t1 = Clock::now();
    enc_cpu.push_back(ThreadCpuUs() - c0);
    g_count = false;
    if (!s.ok()) return state.SkipWithError(s.ToString().c_str());
    allocs += g_allocs, alloc_bytes += g_alloc_bytes, ++encodes;
    const double us = std::chrono::duration<double, std::micro>(t1 - t0).count();
    state.SetIterationTime(us * 1e-6);
    enc_us.push_back(us);
    total_bytes += static_cast<double>(bytes.size());
    const auto t2 = Clock::now();
    if (!decoder.Decode(bytes, sequence).ok()) return state.SkipWithError("decode failed");
    dec_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t2).count());
    k = (k + 1) % kLoopFrames;
    since_key = (since_key + 1) % interval;
  }
  Report(state, m.plan->output_vertex_count(), total_bytes / static_cast<double>(enc_us.size()),
         enc_us, dec_us, allocs, alloc_bytes, encodes, enc_cpu);
}

void Register() {
  for (int level : {0, 1, 2}) {
    std::string l = "L";  // (built with += : GCC 12 warns falsely on "L" + std::to_string())
    l += std::to_string(level);
    l += '/';
    const int iterations = level == 2 ? 240 : 480;
    auto add = [&](const std::string& name, auto fn) {
      std::string full = l;
      full += name;
      benchmark::RegisterBenchmark(full.c_str(), fn)
          ->UseManualTime()
          ->Iterations(iterations)
          ->Unit(benchmark::kMicrosecond);
    };
    add("memcpy_positions", [level](benchmark::State& s) { Memcpy(s, level); });
    for (int speed = 5; speed <= 10; ++speed)
      add(std::string("keyframe_edgebreaker_s").append(std::to_string(speed)).append("_normals"),
          [level, speed](benchmark::State& s) {
            Keyframe(s, level, KeyframeMethod::kEdgebreaker, speed, true);
          });
    // What a stream's keyframe carries (positions, the stretch map, normals unless the codec's
    // `normals` is off), by speed and normal bits: issue 11 chose the default from these rows.
    for (int speed : {7, 8, 9, 10}) {
      const std::string sp = std::to_string(speed);
      add(std::string("keyframe_stream_s").append(sp).append("_normals10_stretch"),
          [level, speed](benchmark::State& s) {
            Keyframe(s, level, KeyframeMethod::kEdgebreaker, speed, true, true, 10);
          });
      add(std::string("keyframe_stream_s").append(sp).append("_normals8_stretch"),
          [level, speed](benchmark::State& s) {
            Keyframe(s, level, KeyframeMethod::kEdgebreaker, speed, true, true, 8);
          });
      add(std::string("keyframe_stream_s").append(sp).append("_stretch"),
          [level, speed](benchmark::State& s) {
            Keyframe(s, level, KeyframeMethod::kEdgebreaker, speed, false, true);
          });
    }
    add("keyframe_stream_sequential_s10_stretch", [level](benchmark::State& s) {
      Keyframe(s, level, KeyframeMethod::kSequential, 10, false, true);
    });
    add("mesh_edgebreaker_s7_positions_only", [level](benchmark::State& s) {
      Keyframe(s, level, KeyframeMethod::kEdgebreaker, 7, false);
    });
    add("mesh_sequential_s7_positions_only", [level](benchmark::State& s) {
      Keyframe(s, level, KeyframeMethod::kSequential, 7, false);
    });
    add("mesh_sequential_s10_positions_only", [level](benchmark::State& s) {
      Keyframe(s, level, KeyframeMethod::kSequential, 10, false);
    });
    for (int speed : {10, 5, 0})
      add(std::string("delta_pointcloud_positions_s").append(std::to_string(speed)),
          [level, speed](benchmark::State& s) {
            Delta(s, level, DeltaFormat::kPositions, speed, true, false, 30);
          });
    add("delta_pointcloud_positions_s10_compression", [level](benchmark::State& s) {
      Delta(s, level, DeltaFormat::kPositions, 10, true, true, 30);
    });
    add("delta_from_previous_int_s10", [level](benchmark::State& s) {
      Delta(s, level, DeltaFormat::kFromPrevious, 10, true, false, 30);
    });
    add("delta_from_previous_int_s10_nopred", [level](benchmark::State& s) {
      Delta(s, level, DeltaFormat::kFromPrevious, 10, false, false, 30);
    });
    add("delta_from_previous_int_s10_compression", [level](benchmark::State& s) {
      Delta(s, level, DeltaFormat::kFromPrevious, 10, true, true, 30);
    });
    add("delta_from_keyframe_int_s10_k30", [level](benchmark::State& s) {
      Delta(s, level, DeltaFormat::kFromKeyframe, 10, true, false, 30);
    });
    add("delta_from_keyframe_int_s10_nopred_k30", [level](benchmark::State& s) {
      Delta(s, level, DeltaFormat::kFromKeyframe, 10, false, false, 30);
    });
    // What a stream sends by default: kFromKeyframe with the stretch scalar (4 components), at
    // the stream's keyframe interval (120 ticks) and at 30.
    add("delta_from_keyframe_int_s10_compression_k30", [level](benchmark::State& s) {
      Delta(s, level, DeltaFormat::kFromKeyframe, 10, true, true, 30);
    });
    add("delta_from_keyframe_int_s10_compression_k120", [level](benchmark::State& s) {
      Delta(s, level, DeltaFormat::kFromKeyframe, 10, true, true, 120);
    });
    // Issue 11: meshoptimizer's vertex codec on the same integer changes (int16, fetch order),
    // with the stretch scalar: chained, and the second payload against the keyframe.
    for (int interval : {30, 120}) {
      const std::string k = std::to_string(interval);
      add(std::string("delta_meshopt_chained_compression_k").append(k),
          [level, interval](benchmark::State& s) {
            Delta(s, level, DeltaFormat::kFromKeyframe, 10, true, true, interval, true);
          });
      add(std::string("delta_meshopt_both_compression_k").append(k),
          [level, interval](benchmark::State& s) {
            Delta(s, level, DeltaFormat::kFromKeyframe, 10, true, true, interval, true, true);
          });
    }
  }
}

}  // namespace
}  // namespace handcast

int main(int argc, char** argv) {
  // BENCH_MALLOPT=1: glibc keeps freed memory (mmap and trim thresholds raised), so Draco's
  // per-encode allocations land on warm pages. It made no measurable difference
  // (docs/performance.md).
  if (const char* m = std::getenv("BENCH_MALLOPT"); m && std::string(m) == "1") {
    mallopt(M_MMAP_THRESHOLD, 64 << 20);
    mallopt(M_TRIM_THRESHOLD, 256 << 20);
  }
  handcast::Register();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
