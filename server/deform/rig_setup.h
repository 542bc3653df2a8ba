// What a rig JSON says about the later stages, read once when a rig is set up: the heat-weight
// parameters ("heat"), the subdivision level ("subdiv"), the wrinkle curves and parameters
// ("wrinkles"); and the weights themselves (artist, or heat weights through the cache).
//
//   "subdiv":   {"level": 2}
//   "wrinkles": {"curves": "../wrinkles/finger.json", "wires_m": 2.0, "compression_onset": 0.03,
//                "r_min_m": 0.0005 (optional: overrides every curve's R_min)}
#pragma once

#include <optional>
#include <string>

#include "rig/rig_config.h"
#include "weights/bone_heat.h"
#include "wrinkle/wrinkle_curves.h"
#include "wrinkle/wrinkle_job.h"

namespace handcast {

struct RigStageConfig {
  BoneHeatOptions heat;
  int subdiv_level = 0;
  std::optional<WrinkleCurveSet> curves;  // loaded from the "wrinkles.curves" file
  WrinkleParams wrinkle;
  float r_min_override_m = -1.0f;
};

// Errors name the rig JSON and the field ("finger.json: wrinkles.wires_m: expected ...").
StatusOr<RigStageConfig> ReadRigStageConfig(const RigConfig& config);

// Artist weights as they are, or heat weights from `cache_dir` (empty: no cache) or computed.
StatusOr<SkinWeights> ResolveSkinWeights(const Rig& rig, WeightSource source,
                                         const BoneHeatOptions& heat, const std::string& cache_dir,
                                         const ProgressFn& progress = {},
                                         bool* from_cache = nullptr);

}  // namespace handcast
