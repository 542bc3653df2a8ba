// Loop subdivision per frame (LoopSubdivider::Refine, one thread) on the welded WebXR hand, the
// welded builtin finger and a ~10k-vertex finger (the size docs/algorithms.md#costs quotes), levels
// 1-3, beside a memcpy of the same bytes the stencil loop streams (stencil table + fine output),
// measured in the same run: the ratio is the figure that holds on a noisy shared machine.
// Also the one-time Create() cost (refiner + stencil table) per mesh and level.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <random>
#include <string>
#include <utility>

#include "mesh/weld.h"
#include "rig/builtin_finger.h"
#include "rig/rig_config.h"
#include "subdiv/loop_subdivider.h"

namespace handcast {
namespace {

enum class MeshId { kHand, kFinger, kFinger10k };

// Welded coarse mesh, positions jittered by up to 1 mm as if skinned (the cost does not depend on
// the values, but this keeps the compiler honest). Empty when the WebXR hand is not installed.
const TriangleMesh& Coarse(MeshId id) {
  static std::map<MeshId, TriangleMesh> cache;
  auto it = cache.find(id);
  if (it != cache.end()) return it->second;
  TriangleMesh asset;
  if (id == MeshId::kHand) {
    auto r = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
    if (r.ok()) asset = r->rig.mesh;
  } else if (id == MeshId::kFinger) {
    asset = MakeBuiltinFinger().mesh;
  } else {
    asset = MakeBuiltinFinger({.ring_spacing_m = 0.0005f, .segments = 48}).mesh;
  }
  TriangleMesh welded = asset.positions_m.empty() ? TriangleMesh{} : WeldByPosition(asset).mesh;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-0.001f, 0.001f);
  for (auto& p : welded.positions_m) p += glm::vec3(u(rng), u(rng), u(rng));
  return cache.emplace(id, std::move(welded)).first->second;
}

// One subdivider per (mesh, level), made on first use.
const LoopSubdivider* Subdivider(MeshId id, int level) {
  static std::map<std::pair<MeshId, int>, LoopSubdivider> cache;
  auto it = cache.find({id, level});
  if (it != cache.end()) return &it->second;
  const TriangleMesh& m = Coarse(id);
  if (m.positions_m.empty()) return nullptr;
  auto s = LoopSubdivider::Create(m, level);
  if (!s.ok()) return nullptr;
  return &cache.emplace(std::make_pair(id, level), std::move(s).value()).first->second;
}

// Bytes one Refine() streams: the stencil table (size per stencil, index + weight per term) and
// the fine positions written. The coarse positions it gathers are small and stay in cache.
std::size_t StreamedBytes(const LoopSubdivider& s) {
  return s.fine_vertex_count() * (sizeof(int) + sizeof(glm::vec3)) + s.stencil_weight_count() * 8;
}

void SetCounters(benchmark::State& state, const LoopSubdivider& s) {
  state.counters["coarse_vertices"] = static_cast<double>(s.coarse_vertex_count());
  state.counters["fine_vertices"] = static_cast<double>(s.fine_vertex_count());
  state.counters["fine_triangles"] = static_cast<double>(s.fine_triangle_count());
  state.counters["terms_per_vertex"] =
      static_cast<double>(s.stencil_weight_count()) / static_cast<double>(s.fine_vertex_count());
}

void BM_Refine(benchmark::State& state, MeshId id) {
  const LoopSubdivider* s = Subdivider(id, static_cast<int>(state.range(0)));
  if (!s) {
    state.SkipWithError("mesh not available (WebXR hand: run scripts/setup.sh)");
    return;
  }
  const std::vector<glm::vec3>& coarse = Coarse(id).positions_m;
  std::vector<glm::vec3> fine(s->fine_vertex_count());
  for (auto _ : state) {
    s->Refine(coarse, fine);
    benchmark::DoNotOptimize(fine.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * s->fine_vertex_count()));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * StreamedBytes(*s)));
  SetCounters(state, *s);
}

// Baseline: stream the same number of bytes with memcpy (read the table-sized input, write the
// fine-sized output).
void BM_Memcpy(benchmark::State& state, MeshId id) {
  const LoopSubdivider* s = Subdivider(id, static_cast<int>(state.range(0)));
  if (!s) {
    state.SkipWithError("mesh not available (WebXR hand: run scripts/setup.sh)");
    return;
  }
  const std::size_t out_bytes = s->fine_vertex_count() * sizeof(glm::vec3);
  const std::size_t in_bytes = StreamedBytes(*s) - out_bytes;
  std::vector<char> in(in_bytes, 1), out(out_bytes);
  for (auto _ : state) {
    for (std::size_t off = 0; off < in_bytes; off += out_bytes)
      std::memcpy(out.data(), in.data() + off, std::min(out_bytes, in_bytes - off));
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * s->fine_vertex_count()));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * StreamedBytes(*s)));
  SetCounters(state, *s);
}

// One-time cost: topology refiner, uniform refinement, stencil table, fine faces.
void BM_Create(benchmark::State& state, MeshId id) {
  const TriangleMesh& m = Coarse(id);
  if (m.positions_m.empty()) {
    state.SkipWithError("mesh not available (WebXR hand: run scripts/setup.sh)");
    return;
  }
  const int level = static_cast<int>(state.range(0));
  std::size_t fine = 0;
  for (auto _ : state) {
    auto s = LoopSubdivider::Create(m, level);
    if (!s.ok()) {
      state.SkipWithError(s.status().ToString().c_str());
      return;
    }
    fine = s->fine_vertex_count();
    benchmark::DoNotOptimize(s->fine_indices().data());
  }
  state.counters["coarse_vertices"] = static_cast<double>(m.vertex_count());
  state.counters["fine_vertices"] = static_cast<double>(fine);
}

BENCHMARK_CAPTURE(BM_Memcpy, hand, MeshId::kHand)->DenseRange(1, 3)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Refine, hand, MeshId::kHand)->DenseRange(1, 3)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Memcpy, finger, MeshId::kFinger)
    ->DenseRange(1, 3)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Refine, finger, MeshId::kFinger)
    ->DenseRange(1, 3)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Memcpy, finger10k, MeshId::kFinger10k)
    ->DenseRange(1, 2)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Refine, finger10k, MeshId::kFinger10k)
    ->DenseRange(1, 2)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Create, hand, MeshId::kHand)->DenseRange(1, 3)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Create, finger, MeshId::kFinger)
    ->DenseRange(1, 3)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Create, finger10k, MeshId::kFinger10k)
    ->DenseRange(1, 2)
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace handcast

BENCHMARK_MAIN();
