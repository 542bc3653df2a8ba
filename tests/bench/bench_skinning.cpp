// Skinning throughput (DQS and LBS, 4 influences, positions + normals, one thread) beside a
// memcpy of the same bytes read and written, measured in the same run: the ratio is the figure
// that holds on a noisy shared machine. Also forward kinematics for the 25-joint WebXR hand.
#include <benchmark/benchmark.h>

#include <cstring>
#include <random>

#include "pose/forward_kinematics.h"
#include "rig/builtin_finger.h"
#include "rig/rig_config.h"
#include "skin/skinning_job.h"

namespace handcast {
namespace {

struct Workload {
  std::vector<glm::vec3> rest_p, rest_n, out_p, out_n;
  std::vector<std::uint16_t> joints;
  std::vector<float> weights;
  std::vector<glm::mat4> skin;
  std::vector<float> scratch;
  std::size_t bytes_per_vertex() const {  // read: p, n, 4 joints, 4 weights; written: p, n
    return 2 * 12 + 4 * 2 + 4 * 4 + 2 * 12;
  }
};

std::vector<glm::mat4> RandomSkin(int joints, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<glm::mat4> skin;
  for (int j = 0; j < joints; ++j)
    skin.push_back(RigidTransform(
        glm::angleAxis(u(rng), glm::normalize(glm::vec3(u(rng), u(rng), u(rng) + 2.0f))),
        0.02f * glm::vec3(u(rng), u(rng), u(rng))));
  return skin;
}

// The WebXR right hand with its artist weights (every vertex carries 4 slots).
const Workload& Hand() {
  static Workload w = [] {
    Workload h;
    auto r = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
    if (!r.ok()) return h;
    h.rest_p = r->rig.mesh.positions_m;
    h.rest_n = r->rig.mesh.normals;
    h.joints = r->rig.artist_weights->joints;
    h.weights = r->rig.artist_weights->weights;
    std::mt19937 rng(7);
    h.skin = RandomSkin(r->rig.skeleton.joint_count(), rng);
    return h;
  }();
  return w;
}

// 100k vertices, 4 random influences each over 25 joints (the worst case: no empty slots).
const Workload& Large() {
  static Workload w = [] {
    Workload h;
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    const std::size_t n = 100000;
    for (std::size_t v = 0; v < n; ++v) {
      h.rest_p.push_back(0.05f * glm::vec3(u(rng), u(rng), u(rng)));
      h.rest_n.push_back(glm::normalize(glm::vec3(u(rng), u(rng), u(rng) + 2.0f)));
      std::vector<std::pair<int, float>> c;
      for (int k = 0; k < 4; ++k)
        c.emplace_back(static_cast<int>(rng() % 25), 0.1f + std::fabs(u(rng)));
      h.joints.resize(4 * (v + 1));
      h.weights.resize(4 * (v + 1));
      PackInfluences(c, 0.0f, &h.joints[4 * v], &h.weights[4 * v]);
    }
    h.skin = RandomSkin(25, rng);
    return h;
  }();
  return w;
}

void RunSkinning(benchmark::State& state, const Workload& src, SkinningMethod method) {
  if (src.rest_p.empty()) {
    state.SkipWithError("WebXR hand not installed (scripts/setup.sh)");
    return;
  }
  Workload w = src;
  w.out_p.resize(w.rest_p.size());
  w.out_n.resize(w.rest_p.size());
  w.scratch.resize(SkinningJob::ScratchFloats(w.skin.size()));
  SkinningJob job;
  job.method = method;
  job.skin_transforms = w.skin;
  job.joint_scratch = w.scratch;
  job.joints = w.joints;
  job.weights = w.weights;
  job.in_positions = w.rest_p;
  job.in_normals = w.rest_n;
  job.out_positions = w.out_p;
  job.out_normals = w.out_n;
  if (!job.ValidateWeights().ok()) {
    state.SkipWithError("invalid job");
    return;
  }
  for (auto _ : state) {
    job.Run();
    benchmark::DoNotOptimize(w.out_p.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * w.rest_p.size()));
  state.SetBytesProcessed(
      static_cast<std::int64_t>(state.iterations() * w.rest_p.size() * w.bytes_per_vertex()));
  state.counters["vertices"] = static_cast<double>(w.rest_p.size());
}

// Baseline: read the same input bytes and write the same output bytes with memcpy.
void RunMemcpy(benchmark::State& state, const Workload& src) {
  if (src.rest_p.empty()) {
    state.SkipWithError("WebXR hand not installed (scripts/setup.sh)");
    return;
  }
  const std::size_t n = src.rest_p.size();
  const std::size_t in_bytes = n * (2 * 12 + 8 + 16);
  const std::size_t out_bytes = n * 2 * 12;
  std::vector<char> in(in_bytes, 1), out(out_bytes);
  for (auto _ : state) {
    // Read everything in, write the output-sized part (the real job reads 48 B and writes 24 B).
    std::memcpy(out.data(), in.data(), out_bytes);
    std::memcpy(out.data(), in.data() + out_bytes, std::min(out_bytes, in_bytes - out_bytes));
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * n));
  state.SetBytesProcessed(
      static_cast<std::int64_t>(state.iterations() * n * src.bytes_per_vertex()));
  state.counters["vertices"] = static_cast<double>(n);
}

void BM_Dqs_Hand(benchmark::State& s) { RunSkinning(s, Hand(), SkinningMethod::kDualQuaternion); }
void BM_Lbs_Hand(benchmark::State& s) { RunSkinning(s, Hand(), SkinningMethod::kLinear); }
void BM_Memcpy_Hand(benchmark::State& s) { RunMemcpy(s, Hand()); }
void BM_Dqs_100k(benchmark::State& s) { RunSkinning(s, Large(), SkinningMethod::kDualQuaternion); }
void BM_Lbs_100k(benchmark::State& s) { RunSkinning(s, Large(), SkinningMethod::kLinear); }
void BM_Memcpy_100k(benchmark::State& s) { RunMemcpy(s, Large()); }
BENCHMARK(BM_Memcpy_Hand);
BENCHMARK(BM_Dqs_Hand);
BENCHMARK(BM_Lbs_Hand);
BENCHMARK(BM_Memcpy_100k);
BENCHMARK(BM_Dqs_100k);
BENCHMARK(BM_Lbs_100k);

// Pose from angles + skinning transforms, WebXR hand (25 joints), every joint bent.
void BM_PoseFromAngles_Hand(benchmark::State& state) {
  auto r = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
  if (!r.ok()) {
    state.SkipWithError("WebXR hand not installed");
    return;
  }
  const Rig& rig = r->rig;
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  for (auto& a : s.angles_rad) a = glm::vec3(0.5f, 0.1f, 0.05f);
  std::vector<glm::mat4> posed(s.angles_rad.size()), skin(posed.size());
  PoseJob job{&rig.skeleton, rig.joint_axes, &s, posed, skin};
  for (auto _ : state) {
    job.Run();
    benchmark::DoNotOptimize(skin.data());
    benchmark::ClobberMemory();
  }
  state.counters["joints"] = static_cast<double>(posed.size());
}
BENCHMARK(BM_PoseFromAngles_Hand)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace handcast

BENCHMARK_MAIN();
