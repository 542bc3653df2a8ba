// The geometry pipeline per frame, one thread: pose → skin → subdivide → stretch → wrinkles →
// normals, with each stage's share (from DeformTimings, the same clocks the server reports).
// Goal: ≤ 1.5 ms per frame for the WebXR hand at level 2. One-time preparation separately. A
// memcpy of the frame's output bytes, in the same run, is the baseline for the ratio.
//
// Normals alone (issue 11): the pipeline's VertexNormalPlan gather on the level-2 hand's
// wrinkled surface, beside the scatter formula it replaced (kept here only as the baseline) and a
// memcpy of the same bytes (positions in, normals out: 12 B per vertex each way).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <glm/geometric.hpp>
#include <map>

#include "deform/deform_plan.h"
#include "deform/rig_setup.h"
#include "mesh/vertex_normal_plan.h"
#include "rig/rig_config.h"
#include "support/scatter_normals.h"

namespace handcast {
namespace {

struct Loaded {
  LoadedRig rig;
  RigStageConfig stages;
  SkinWeights weights;
  bool ok = false;
};

const Loaded& Get(const std::string& name) {
  static std::map<std::string, Loaded> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second;
  Loaded& l = cache[name];
  auto r = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/" + name);
  if (!r.ok()) return l;
  l.rig = std::move(r).value();
  auto s = ReadRigStageConfig(l.rig.config);
  if (!s.ok()) return l;
  l.stages = std::move(s).value();
  auto w = ResolveSkinWeights(l.rig.rig, l.rig.rig.default_weights, l.stages.heat, "");
  if (!w.ok()) return l;
  l.weights = std::move(w).value();
  l.ok = true;
  return l;
}

// A curled hand or finger: every flexion joint bent, so every wrinkle curve works.
JointSample Curl(const Rig& rig, float deg) {
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  for (int j = 0; j < rig.skeleton.joint_count(); ++j) {
    const std::string& n = rig.skeleton.names[static_cast<std::size_t>(j)];
    if (n.find("phalanx") != std::string::npos)
      s.angles_rad[static_cast<std::size_t>(j)].x = glm::radians(deg);
  }
  return s;
}

void Frame(benchmark::State& state, const std::string& rig_name, int level, bool wrinkles) {
  const Loaded& l = Get(rig_name);
  if (!l.ok) {
    state.SkipWithError("rig not available (scripts/setup.sh)");
    return;
  }
  DeformOptions o;
  o.subdiv_level = level;
  o.wrinkles = wrinkles;
  o.wrinkle = l.stages.wrinkle;
  auto plan =
      DeformPlan::Create(l.rig.rig, l.weights, l.stages.curves ? &*l.stages.curves : nullptr, o);
  if (!plan.ok()) {
    state.SkipWithError(plan.status().ToString().c_str());
    return;
  }
  DeformFrame f = DeformFrame::For(**plan);
  // Alternate two poses so no stage can reuse the previous frame's answer.
  const JointSample a = Curl(l.rig.rig, 60.0f), b = Curl(l.rig.rig, 75.0f);
  DeformTimings sum;
  bool flip = false;
  for (auto _ : state) {
    (void)RunDeform(**plan, flip ? a : b, f);
    flip = !flip;
    benchmark::DoNotOptimize(f.out_positions_m.data());
    sum.pose_us += f.timings.pose_us;
    sum.skin_us += f.timings.skin_us;
    sum.subdiv_us += f.timings.subdiv_us;
    sum.stretch_us += f.timings.stretch_us;
    sum.wrinkle_us += f.timings.wrinkle_us;
    sum.normals_us += f.timings.normals_us;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["vertices"] = static_cast<double>(f.out_positions_m.size());
  state.counters["pose_us"] = sum.pose_us / n;
  state.counters["skin_us"] = sum.skin_us / n;
  state.counters["subdiv_us"] = sum.subdiv_us / n;
  state.counters["stretch_us"] = sum.stretch_us / n;
  state.counters["wrinkle_us"] = sum.wrinkle_us / n;
  state.counters["normals_us"] = sum.normals_us / n;
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * f.out_positions_m.size()));
}

void Prepare(benchmark::State& state, const std::string& rig_name, int level) {
  const Loaded& l = Get(rig_name);
  if (!l.ok) {
    state.SkipWithError("rig not available (scripts/setup.sh)");
    return;
  }
  DeformOptions o;
  o.subdiv_level = level;
  o.wrinkles = true;
  for (auto _ : state) {
    auto plan = DeformPlan::Create(l.rig.rig, l.weights, &*l.stages.curves, o);
    benchmark::DoNotOptimize(plan.ok());
  }
}

// Baseline: copying the bytes one output frame holds (positions + normals).
void Memcpy(benchmark::State& state, std::size_t vertices) {
  std::vector<char> in(vertices * 24, 1), out(vertices * 24);
  for (auto _ : state) {
    std::memcpy(out.data(), in.data(), in.size());
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.counters["vertices"] = static_cast<double>(vertices);
}

// The level-2 hand's surface after a curled frame (positions and triangles the normals run on).
struct Surface {
  std::vector<glm::vec3> positions;
  std::vector<std::uint32_t> indices;
  bool ok = false;
};

const Surface& HandSurface(int level) {
  static std::map<int, Surface> cache;
  if (auto it = cache.find(level); it != cache.end()) return it->second;
  Surface& s = cache[level];
  const Loaded& l = Get("webxr-right.json");
  if (!l.ok || !l.stages.curves) return s;
  DeformOptions o;
  o.subdiv_level = level;
  o.wrinkle = l.stages.wrinkle;
  auto plan = DeformPlan::Create(l.rig.rig, l.weights, &*l.stages.curves, o);
  if (!plan.ok()) return s;
  DeformFrame f = DeformFrame::For(**plan);
  if (!RunDeform(**plan, Curl(l.rig.rig, 75.0f), f).ok()) return s;
  s.positions = f.out_positions_m;
  s.indices.assign((*plan)->output_indices().begin(), (*plan)->output_indices().end());
  s.ok = true;
  return s;
}

void NormalsGather(benchmark::State& state, int level) {
  const Surface& s = HandSurface(level);
  if (!s.ok) return state.SkipWithError("WebXR hand not installed (scripts/setup.sh)");
  auto plan = VertexNormalPlan::Create(s.positions.size(), s.indices);
  if (!plan.ok()) return state.SkipWithError(plan.status().ToString().c_str());
  std::vector<glm::vec4> faces(plan->face_scratch_size());
  std::vector<glm::vec3> normals(s.positions.size());
  for (auto _ : state) {
    plan->Compute(s.positions, faces, normals);
    benchmark::DoNotOptimize(normals.data());
    benchmark::ClobberMemory();
  }
  state.counters["vertices"] = static_cast<double>(s.positions.size());
}

// Baseline only: the scatter formula the pipeline ran before VertexNormalPlan.
void NormalsScatter(benchmark::State& state, int level) {
  const Surface& s = HandSurface(level);
  if (!s.ok) return state.SkipWithError("WebXR hand not installed (scripts/setup.sh)");
  std::vector<glm::vec3> normals(s.positions.size());
  for (auto _ : state) {
    reference::ScatterNormals(s.positions, s.indices, normals);
    benchmark::DoNotOptimize(normals.data());
    benchmark::ClobberMemory();
  }
  state.counters["vertices"] = static_cast<double>(s.positions.size());
}

// Baseline: the bytes the normals pass reads and writes, positions copied to the normals.
void NormalsMemcpy(benchmark::State& state, int level) {
  const Surface& s = HandSurface(level);
  if (!s.ok) return state.SkipWithError("WebXR hand not installed (scripts/setup.sh)");
  std::vector<glm::vec3> normals(s.positions.size());
  for (auto _ : state) {
    std::memcpy(normals.data(), s.positions.data(), s.positions.size() * sizeof(glm::vec3));
    benchmark::DoNotOptimize(normals.data());
    benchmark::ClobberMemory();
  }
  state.counters["vertices"] = static_cast<double>(s.positions.size());
}

BENCHMARK_CAPTURE(NormalsMemcpy, hand_level2, 2)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(NormalsScatter, hand_level2, 2)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(NormalsGather, hand_level2, 2)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Memcpy, hand_level2_output, 18514)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Frame, hand_level0_wrinkles, "webxr-right.json", 0, true)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Frame, hand_level1_wrinkles, "webxr-right.json", 1, true)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Frame, hand_level2_wrinkles, "webxr-right.json", 2, true)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Frame, hand_level2_plain, "webxr-right.json", 2, false)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Frame, finger_level1_wrinkles, "finger.json", 1, true)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Frame, finger_level2_wrinkles, "finger.json", 2, true)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Frame, finger_level3_wrinkles, "finger.json", 3, true)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Prepare, hand_level2, "webxr-right.json", 2)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Prepare, finger_level2, "finger.json", 2)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Prepare, finger_level3, "finger.json", 3)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace handcast

BENCHMARK_MAIN();
