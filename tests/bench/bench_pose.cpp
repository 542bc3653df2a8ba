// Joint poses to a sample (JointPoseConverter::Convert, what the server runs for every
// `joint_poses` sample) on npm iwer's recorded pinch and relaxed hands (support/
// iwer_hand_poses.h), with and without the contact step (joint_poses.h, Contacts). The relaxed
// hand has no contact (the step returns at once): its figure is the converter's own cost, the
// baseline of the same run.
#include <benchmark/benchmark.h>

#include <string>

#include "pose/joint_poses.h"
#include "rig/rig_config.h"
#include "support/iwer_hand_poses.h"

namespace handcast {
namespace {

void Run(benchmark::State& state, const char* pose_name, bool contacts) {
  auto loaded = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
  auto pose = test::IwerHandPose(pose_name, true);
  if (!loaded.ok() || !pose) {
    state.SkipWithError("the WebXR hand or npm iwer is not installed (scripts/setup.sh)");
    return;
  }
  JointPoseChecks checks;
  checks.close_contacts = contacts;
  auto conv = JointPoseConverter::Create(loaded->rig, checks);
  if (!conv.ok()) {
    state.SkipWithError(conv.status().ToString().c_str());
    return;
  }
  const auto in = test::Placed(*pose, {0.15f, 1.25f, -0.35f}, glm::quat(1.0f, 0.0f, 0.0f, 0.0f));
  JointSample out;
  int clamped = 0;
  for (auto _ : state) {
    const Status st = conv->Convert(in, &out, &clamped);
    benchmark::DoNotOptimize(out.angles_rad.data());
    if (!st.ok()) state.SkipWithError(st.ToString().c_str());
  }
}

void BM_ConvertPinch(benchmark::State& state) { Run(state, "pinch", true); }
void BM_ConvertPinchNoContacts(benchmark::State& state) { Run(state, "pinch", false); }
void BM_ConvertRelaxed(benchmark::State& state) { Run(state, "relaxed", true); }
BENCHMARK(BM_ConvertPinch);
BENCHMARK(BM_ConvertPinchNoContacts);
BENCHMARK(BM_ConvertRelaxed);

}  // namespace
}  // namespace handcast

BENCHMARK_MAIN();
