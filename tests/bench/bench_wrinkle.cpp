// The wrinkle stage per frame, one thread: StretchFieldJob (tensors only, and with the per-vertex
// compression map for viewers), vertex normals (ComputeVertexNormals, which the caller runs
// before WrinkleJob), WrinkleJob, and stretch + wrinkle together; beside a memcpy of the
// positions measured in the same run (the ratio is the figure that holds on a noisy shared
// machine). Also the one-time costs: StretchField::Create and BindWrinkleCurves.
//
// Meshes: the builtin finger (≈1.3k vertices) and a fine builtin finger (≈22k vertices, the size
// of a subdivided hand), each with 10 curves (palmar creases and dorsal knuckle lines at the
// MCP, PIP and DIP), skinned by DQS with MCP 45°, PIP 60°, DIP 30°. Weights are a smooth ramp
// in z across each joint (the cost does not depend on them; heat weights on 22k vertices would
// only slow the set-up).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <glm/geometric.hpp>
#include <map>
#include <numbers>
#include <string>

#include "mesh/weld.h"
#include "pose/forward_kinematics.h"
#include "rig/builtin_finger.h"
#include "skin/skinning_job.h"
#include "wrinkle/stretch_field.h"
#include "wrinkle/wrinkle_binding.h"
#include "wrinkle/wrinkle_job.h"

namespace handcast {
namespace {

enum class MeshId { kFinger, kFinger22k };

// Joint z of the builtin finger (builtin_finger.h) and the ramp half-width across each.
constexpr float kJointZ[] = {0.0f, -0.045f, -0.070f};  // MCP, PIP, DIP
constexpr float kRampM = 0.004f;

SkinWeights RampWeights(const Rig& rig) {
  const int mcp = rig.skeleton.Find("index-finger-phalanx-proximal");
  SkinWeights w;
  const std::size_t n = rig.mesh.vertex_count();
  w.joints.assign(4 * n, 0);
  w.weights.assign(4 * n, 0.0f);
  for (std::size_t v = 0; v < n; ++v) {
    const float z = rig.mesh.positions_m[v].z;
    // Bone k (0: metacarpal, 1: proximal, 2: intermediate, 3: distal) above joint k, ramped.
    std::vector<std::pair<int, float>> cand;
    int bone = 0;
    while (bone < 3 && z < kJointZ[bone] - kRampM) ++bone;
    if (bone < 3 && z < kJointZ[bone] + kRampM) {
      const float t = (kJointZ[bone] + kRampM - z) / (2 * kRampM);
      const float s = t * t * (3 - 2 * t);
      cand = {{mcp - 1 + bone, 1 - s}, {mcp + bone, s}};
    } else {
      cand = {{mcp - 1 + bone, 1.0f}};
    }
    PackInfluences(cand, 0.0f, &w.joints[4 * v], &w.weights[4 * v]);
  }
  return w;
}

// 10 curves on the finger's surface, from its cross-section formula (builtin_finger.cpp).
WrinkleCurveSet Curves() {
  auto on_finger = [](float z, float phi_deg) {
    const float rx = z > -0.045f ? 0.0105f - 0.0015f * (z / -0.045f)
                                 : 0.009f - 0.001f * ((z + 0.045f) / -0.025f);
    const float phi = glm::radians(phi_deg);
    return glm::vec3(rx * std::cos(phi),
                     0.85f * rx * std::sin(phi) * (std::sin(phi) < 0 ? 1.08f : 1.0f), z);
  };
  struct Spec {
    float z, phi0, phi1;
    bool palmar;
  };
  const Spec specs[] = {{0.002f, 210, 330, true},  {-0.002f, 210, 330, true},
                        {0.0f, 30, 150, false},    {-0.043f, 210, 330, true},
                        {-0.047f, 210, 330, true}, {-0.045f, 30, 150, false},
                        {-0.068f, 215, 325, true}, {-0.072f, 215, 325, true},
                        {-0.070f, 35, 145, false}, {-0.058f, 220, 320, true}};
  WrinkleCurveSet set;
  for (const Spec& s : specs) {
    WrinkleCurve c;
    c.side = s.palmar ? WrinkleSide::kPalmar : WrinkleSide::kDorsal;
    for (int i = 0; i <= 8; ++i)
      c.points_m.push_back(on_finger(s.z, s.phi0 + (s.phi1 - s.phi0) * static_cast<float>(i) / 8));
    c.width_m = 0.004f;
    c.max_height_m = 0.0012f;
    c.r_min_m = 0.0006f;
    set.curves.push_back(std::move(c));
  }
  return set;
}

struct Scene {
  TriangleMesh rest;                // welded
  std::vector<glm::vec3> deformed;  // skinned, welded order
  std::vector<glm::vec3> normals;
  WrinkleCurveSet curves;
  StretchField field;
  WrinkleBinding binding;
};

const Scene& GetScene(MeshId id) {
  static std::map<MeshId, Scene> cache;
  auto it = cache.find(id);
  if (it != cache.end()) return it->second;
  const Rig rig = id == MeshId::kFinger
                      ? MakeBuiltinFinger()
                      : MakeBuiltinFinger({.ring_spacing_m = 0.0005f, .segments = 96});
  Scene s;
  const WeldedMesh welded = WeldByPosition(rig.mesh);
  s.rest = welded.mesh;

  const Skeleton& sk = rig.skeleton;
  JointSample sample = JointSample::Bind(sk.joint_count());
  const char* names[] = {"index-finger-phalanx-proximal", "index-finger-phalanx-intermediate",
                         "index-finger-phalanx-distal"};
  const float deg[] = {45.0f, 60.0f, 30.0f};
  for (int j = 0; j < 3; ++j)
    sample.angles_rad[static_cast<std::size_t>(sk.Find(names[j]))].x = glm::radians(deg[j]);
  std::vector<glm::mat4> posed(static_cast<std::size_t>(sk.joint_count())), skin(posed.size());
  PoseJob pose{&sk, rig.joint_axes, &sample, posed, skin};
  pose.Run();
  const SkinWeights w = RampWeights(rig);
  std::vector<glm::vec3> asset(rig.mesh.vertex_count());
  std::vector<float> scratch(SkinningJob::ScratchFloats(skin.size()));
  SkinningJob job;
  job.skin_transforms = skin;
  job.joint_scratch = scratch;
  job.joints = w.joints;
  job.weights = w.weights;
  job.in_positions = rig.mesh.positions_m;
  job.out_positions = asset;
  job.Run();
  s.deformed.resize(s.rest.vertex_count());
  for (std::size_t v = 0; v < s.deformed.size(); ++v)
    s.deformed[v] = asset[welded.vertex_from_welded[v]];
  s.normals.resize(s.deformed.size());
  ComputeVertexNormals(s.deformed, s.rest.indices, s.normals);

  s.curves = Curves();
  s.field = std::move(StretchField::Create(s.rest.positions_m, s.rest.indices)).value();
  auto b = BindWrinkleCurves(s.rest.positions_m, s.rest.indices, s.curves);
  if (!b.ok()) std::fprintf(stderr, "binding failed: %s\n", b.status().ToString().c_str());
  s.binding = std::move(b).value();
  return cache.emplace(id, std::move(s)).first->second;
}

void SetCounters(benchmark::State& state, const Scene& s) {
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * s.rest.vertex_count()));
  state.counters["vertices"] = static_cast<double>(s.rest.vertex_count());
  state.counters["triangles"] = static_cast<double>(s.rest.triangle_count());
  state.counters["bound_vertices"] = static_cast<double>(s.binding.bound_vertices.size());
  state.counters["measure_triangles"] = static_cast<double>(s.binding.measure_triangles.size());
}

// Baseline: copy the positions once (what WrinkleJob does for vertices no curve reaches).
void BM_Memcpy(benchmark::State& state, MeshId id) {
  const Scene& s = GetScene(id);
  std::vector<glm::vec3> out(s.deformed.size());
  for (auto _ : state) {
    std::memcpy(out.data(), s.deformed.data(), s.deformed.size() * sizeof(glm::vec3));
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  SetCounters(state, s);
}

// Arg 0: only the triangles the curves measure (what WrinkleJob reads); 1: every triangle's
// tensor; 2: every tensor plus the per-vertex compression map sent to viewers; 3: every tensor
// plus the per-triangle compression only (2 minus 3 is the per-vertex averaging).
void BM_StretchField(benchmark::State& state, MeshId id) {
  const Scene& s = GetScene(id);
  const int mode = static_cast<int>(state.range(0));
  std::vector<SymmetricTensor2> tensors(s.field.triangle_count());
  std::vector<float> compression(mode == 2 ? s.deformed.size() : 0);
  std::vector<float> triangle_compression(mode >= 2 ? s.field.triangle_count() : 0);
  StretchFieldJob job{&s.field, s.deformed, tensors, {}, {}, compression, {}, triangle_compression};
  if (mode == 0) job.triangles = s.binding.measure_triangle_set;
  if (!job.Validate().ok()) return state.SkipWithError("invalid job");
  for (auto _ : state) {
    job.Run();
    benchmark::DoNotOptimize(tensors.data());
    benchmark::ClobberMemory();
  }
  SetCounters(state, s);
}

void BM_Normals(benchmark::State& state, MeshId id) {
  const Scene& s = GetScene(id);
  std::vector<glm::vec3> normals(s.deformed.size());
  for (auto _ : state) {
    ComputeVertexNormals(s.deformed, s.rest.indices, normals);
    benchmark::DoNotOptimize(normals.data());
    benchmark::ClobberMemory();
  }
  SetCounters(state, s);
}

void BM_WrinkleJob(benchmark::State& state, MeshId id) {
  const Scene& s = GetScene(id);
  std::vector<SymmetricTensor2> tensors(s.field.triangle_count());
  StretchFieldJob stretch{&s.field, s.deformed, tensors, {}, {}, {}, {}, {}};
  stretch.Run();
  std::vector<glm::vec3> out(s.deformed.size());
  WrinkleContext context;
  context.Prepare(s.binding);
  WrinkleJob job;
  job.binding = &s.binding;
  job.triangle_tensor = tensors;
  job.in_positions_m = s.deformed;
  job.in_normals = s.normals;
  job.out_positions_m = out;
  job.context = &context;
  if (!job.Validate().ok()) return state.SkipWithError("invalid job");
  for (auto _ : state) {
    job.Run();
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  SetCounters(state, s);
  float max_h = 0.0f;
  for (float h : context.curve_height_m) max_h = std::max(max_h, h);
  state.counters["max_fold_mm"] = 1e3 * max_h;  // a check that the scene does wrinkle
}

// The stage as the pipeline runs it after the normals: stretch tensors then wrinkles. Arg 0:
// tensors of the measured triangles only; 1: all tensors plus the compression map for viewers.
void BM_StretchAndWrinkle(benchmark::State& state, MeshId id) {
  const Scene& s = GetScene(id);
  const bool with_map = state.range(0) != 0;
  std::vector<SymmetricTensor2> tensors(s.field.triangle_count());
  std::vector<float> compression(with_map ? s.deformed.size() : 0);
  std::vector<float> triangle_compression(with_map ? s.field.triangle_count() : 0);
  StretchFieldJob stretch{&s.field, s.deformed,  tensors, {},
                          {},       compression, {},      triangle_compression};
  if (!with_map) stretch.triangles = s.binding.measure_triangle_set;
  std::vector<glm::vec3> out(s.deformed.size());
  WrinkleContext context;
  context.Prepare(s.binding);
  WrinkleJob job;
  job.binding = &s.binding;
  job.triangle_tensor = tensors;
  job.in_positions_m = s.deformed;
  job.in_normals = s.normals;
  job.out_positions_m = out;
  job.context = &context;
  for (auto _ : state) {
    stretch.Run();
    job.Run();
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  SetCounters(state, s);
}

// One-time: the stretch field's rest data, and binding the 10 curves (kd-tree included).
void BM_CreateStretchField(benchmark::State& state, MeshId id) {
  const Scene& s = GetScene(id);
  for (auto _ : state) {
    auto f = StretchField::Create(s.rest.positions_m, s.rest.indices);
    benchmark::DoNotOptimize(f.ok());
  }
  SetCounters(state, s);
}

void BM_Bind(benchmark::State& state, MeshId id) {
  const Scene& s = GetScene(id);
  for (auto _ : state) {
    auto b = BindWrinkleCurves(s.rest.positions_m, s.rest.indices, s.curves);
    benchmark::DoNotOptimize(b.ok());
  }
  SetCounters(state, s);
}

#define HANDCAST_WRINKLE_BENCH(fn, ...)                                                      \
  BENCHMARK_CAPTURE(fn, finger, MeshId::kFinger) __VA_ARGS__->Unit(benchmark::kMicrosecond); \
  BENCHMARK_CAPTURE(fn, finger22k, MeshId::kFinger22k) __VA_ARGS__->Unit(benchmark::kMicrosecond)

HANDCAST_WRINKLE_BENCH(BM_Memcpy);
HANDCAST_WRINKLE_BENCH(BM_StretchField, ->Arg(0)->Arg(1)->Arg(2)->Arg(3));
HANDCAST_WRINKLE_BENCH(BM_Normals);
HANDCAST_WRINKLE_BENCH(BM_WrinkleJob);
HANDCAST_WRINKLE_BENCH(BM_StretchAndWrinkle, ->Arg(0)->Arg(1));
HANDCAST_WRINKLE_BENCH(BM_CreateStretchField);
HANDCAST_WRINKLE_BENCH(BM_Bind);

}  // namespace
}  // namespace handcast

BENCHMARK_MAIN();
