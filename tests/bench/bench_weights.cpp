// Bone-heat weights (one-time rig preparation): the whole computation on the WebXR hand (1360
// vertices, 24 bone segments) and on a ~20k-vertex builtin finger, split into its stages
// (visibility ray casts, assembly, LDLT factorisation, per-bone back-substitution) from the
// progress callback. Beside them, the baseline a cached start pays instead: decoding the same
// weights from the cache bytes, measured in the same run.
#include <benchmark/benchmark.h>

#include <chrono>
#include <string>

#include "mesh/weld.h"
#include "rig/builtin_finger.h"
#include "rig/rig_config.h"
#include "weights/bone_heat.h"
#include "weights/bone_visibility.h"
#include "weights/cotangent_laplacian.h"
#include "weights/weight_cache.h"

namespace handcast {
namespace {

using Clock = std::chrono::steady_clock;

const Rig* Hand() {
  static const Rig* rig = []() -> const Rig* {
    auto r = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
    return r.ok() ? new Rig(std::move(r->rig)) : nullptr;
  }();
  return rig;
}

// MakeBuiltinFinger clamps the ring spacing to at least 0.5 mm; 88 segments then give 20154
// vertices (96 would give 21986).
const Rig* Finger20k() {
  static const Rig* rig = new Rig(MakeBuiltinFinger({0.0005f, 88}));
  return rig;
}

// Times between the stage boundaries the progress callback reports.
struct StageTimes {
  Clock::time_point visibility_begin, visibility_end, factor_begin, factor_end, solve_begin;
  ProgressFn Callback() {
    return [this](std::string_view stage, double f) {
      const auto now = Clock::now();
      if (stage == "visibility" && f == 0.0) visibility_begin = now;
      if (stage == "visibility" && f == 1.0) visibility_end = now;
      if (stage == "factor" && f == 0.0) factor_begin = now;
      if (stage == "factor" && f == 1.0) factor_end = now;
      if (stage == "solve" && f == 0.0) solve_begin = now;
    };
  }
};

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

void RunBoneHeat(benchmark::State& state, const Rig* rig, bool visibility) {
  if (rig == nullptr) {
    state.SkipWithError("WebXR hand not installed (npm install)");
    return;
  }
  BoneHeatOptions options;
  options.visibility = visibility;
  StageTimes t;
  const ProgressFn progress = t.Callback();
  double visibility_ms = 0, assemble_ms = 0, factor_ms = 0, solve_ms = 0;
  for (auto _ : state) {
    auto w = ComputeBoneHeatWeights(rig->mesh, rig->skeleton, options, progress);
    const auto end = Clock::now();
    if (!w.ok()) {
      state.SkipWithError(w.status().ToString().c_str());
      return;
    }
    benchmark::DoNotOptimize(w->weights.data());
    visibility_ms += Ms(t.visibility_end - t.visibility_begin);
    assemble_ms += Ms(t.factor_begin - t.visibility_end);
    factor_ms += Ms(t.factor_end - t.factor_begin);
    solve_ms += Ms(end - t.solve_begin);
  }
  const auto avg = benchmark::Counter::kAvgIterations;
  state.counters["visibility_ms"] = benchmark::Counter(visibility_ms, avg);
  state.counters["assemble_ms"] = benchmark::Counter(assemble_ms, avg);
  state.counters["factor_ms"] = benchmark::Counter(factor_ms, avg);
  state.counters["solve_ms"] = benchmark::Counter(solve_ms, avg);
  state.counters["vertices"] = static_cast<double>(rig->mesh.vertex_count());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * rig->mesh.vertex_count()));
}

// The visibility stage alone, on the welded surface with the rig's bone segments.
void RunVisibility(benchmark::State& state, const Rig* rig) {
  if (rig == nullptr) {
    state.SkipWithError("WebXR hand not installed (npm install)");
    return;
  }
  const TriangleMesh surface = WeldByPosition(rig->mesh).mesh;
  std::vector<BoneSegment> segments;
  for (int c = 0; c < rig->skeleton.joint_count(); ++c) {
    const int p = rig->skeleton.parents[static_cast<std::size_t>(c)];
    if (p >= 0)
      segments.push_back({glm::vec3(rig->skeleton.bind_world[static_cast<std::size_t>(p)][3]),
                          glm::vec3(rig->skeleton.bind_world[static_cast<std::size_t>(c)][3]), p});
  }
  std::size_t rays = 0;
  for (auto _ : state) {
    auto nearest = FindNearestVisibleBones(surface, segments, {});
    if (!nearest.ok()) {
      state.SkipWithError(nearest.status().ToString().c_str());
      return;
    }
    rays = nearest->rays_cast;
    benchmark::DoNotOptimize(nearest->joints.data());
  }
  state.counters["rays"] = static_cast<double>(rays);
  state.counters["rays_per_s"] = benchmark::Counter(static_cast<double>(rays * state.iterations()),
                                                    benchmark::Counter::kIsRate);
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * surface.vertex_count()));
}

void RunLaplacian(benchmark::State& state, const Rig* rig) {
  const TriangleMesh surface = WeldByPosition(rig->mesh).mesh;
  for (auto _ : state) {
    CotangentLaplacian l = BuildCotangentLaplacian(surface);
    benchmark::DoNotOptimize(l.values.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * surface.vertex_count()));
}

// Baseline: what a start with a warm cache pays instead of the computation.
void RunCacheDecode(benchmark::State& state, const Rig* rig) {
  if (rig == nullptr) {
    state.SkipWithError("WebXR hand not installed (npm install)");
    return;
  }
  auto w = ComputeBoneHeatWeights(rig->mesh, rig->skeleton);
  if (!w.ok()) {
    state.SkipWithError(w.status().ToString().c_str());
    return;
  }
  const std::uint64_t key = WeightCacheKey(rig->mesh, rig->skeleton, {});
  const std::string bytes = EncodeWeightCache(*w, key);
  for (auto _ : state) {
    // The key is part of the price: a cached start hashes the mesh to find its file.
    const std::uint64_t k = WeightCacheKey(rig->mesh, rig->skeleton, {});
    auto decoded =
        DecodeWeightCache(bytes, k, rig->mesh.vertex_count(), rig->skeleton.joint_count());
    benchmark::DoNotOptimize(decoded.ok());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * rig->mesh.vertex_count()));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * bytes.size()));
}

void BM_BoneHeat_Hand(benchmark::State& s) { RunBoneHeat(s, Hand(), true); }
void BM_BoneHeatNoVisibility_Hand(benchmark::State& s) { RunBoneHeat(s, Hand(), false); }
void BM_Visibility_Hand(benchmark::State& s) { RunVisibility(s, Hand()); }
void BM_CacheDecode_Hand(benchmark::State& s) { RunCacheDecode(s, Hand()); }
void BM_BoneHeat_Finger20k(benchmark::State& s) { RunBoneHeat(s, Finger20k(), true); }
void BM_BoneHeatNoVisibility_Finger20k(benchmark::State& s) { RunBoneHeat(s, Finger20k(), false); }
void BM_Visibility_Finger20k(benchmark::State& s) { RunVisibility(s, Finger20k()); }
void BM_Laplacian_Finger20k(benchmark::State& s) { RunLaplacian(s, Finger20k()); }
void BM_CacheDecode_Finger20k(benchmark::State& s) { RunCacheDecode(s, Finger20k()); }

BENCHMARK(BM_CacheDecode_Hand)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Visibility_Hand)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BoneHeatNoVisibility_Hand)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BoneHeat_Hand)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CacheDecode_Finger20k)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Laplacian_Finger20k)->Unit(benchmark::kMillisecond)->Iterations(10);
BENCHMARK(BM_Visibility_Finger20k)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_BoneHeatNoVisibility_Finger20k)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_BoneHeat_Finger20k)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace
}  // namespace handcast

BENCHMARK_MAIN();
