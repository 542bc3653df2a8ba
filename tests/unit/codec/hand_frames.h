// Real deformed frames of the WebXR right hand (configs/rigs/webxr-right.json) for the codec
// tests: a curled pose at levels 0–2 with wrinkles, normals and the stretch map on. Loaded once
// per test binary; null when the hand is not installed (scripts/setup.sh).
#pragma once

#include <glm/trigonometric.hpp>
#include <map>
#include <memory>
#include <string>

#include "deform/deform_plan.h"
#include "deform/rig_setup.h"
#include "rig/rig_config.h"

namespace handcast::testing {

struct HandFrame {
  std::unique_ptr<DeformPlan> plan;
  DeformFrame frame;
};

struct HandRig {
  LoadedRig loaded;
  RigStageConfig stages;
  SkinWeights weights;
};

inline const HandRig* LoadHandRig() {
  static std::unique_ptr<HandRig> rig = [] {
    std::unique_ptr<HandRig> r;
    auto loaded = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
    if (!loaded.ok()) return r;
    auto h = std::make_unique<HandRig>();
    h->loaded = std::move(loaded).value();
    auto stages = ReadRigStageConfig(h->loaded.config);
    if (!stages.ok()) return r;
    h->stages = std::move(stages).value();
    auto w = ResolveSkinWeights(h->loaded.rig, h->loaded.rig.default_weights, h->stages.heat, "");
    if (!w.ok()) return r;
    h->weights = std::move(w).value();
    return std::unique_ptr<HandRig>(std::move(h));
  }();
  return rig.get();
}

// Every phalanx flexed by `deg`.
inline JointSample CurledSample(const Rig& rig, float deg) {
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  for (int j = 0; j < rig.skeleton.joint_count(); ++j)
    if (rig.skeleton.names[static_cast<std::size_t>(j)].find("phalanx") != std::string::npos)
      s.angles_rad[static_cast<std::size_t>(j)].x = glm::radians(deg);
  return s;
}

// The hand at `level`, curled by `deg`, wrinkles and stretch map on. Null if not installed.
inline const HandFrame* CurledHand(int level, float deg = 60.0f) {
  static std::map<std::pair<int, float>, std::unique_ptr<HandFrame>> cache;
  auto key = std::make_pair(level, deg);
  if (auto it = cache.find(key); it != cache.end()) return it->second.get();
  const HandRig* rig = LoadHandRig();
  if (!rig) return nullptr;
  DeformOptions o;
  o.subdiv_level = level;
  o.wrinkles = rig->stages.curves.has_value();
  o.stretch_map = true;
  o.wrinkle = rig->stages.wrinkle;
  auto plan = DeformPlan::Create(rig->loaded.rig, rig->weights,
                                 rig->stages.curves ? &*rig->stages.curves : nullptr, o);
  if (!plan.ok()) return nullptr;
  auto h = std::make_unique<HandFrame>();
  h->plan = std::move(plan).value();
  h->frame = DeformFrame::For(*h->plan);
  if (!RunDeform(*h->plan, CurledSample(rig->loaded.rig, deg), h->frame).ok()) return nullptr;
  return (cache[key] = std::move(h)).get();
}

}  // namespace handcast::testing
