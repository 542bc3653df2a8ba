// The geometry half of the frame pipeline: everything prepared once per (rig, weights, options)
// in DeformPlan, the per-frame buffers in DeformFrame, and RunDeform(), which writes the order
// of the stages in one place:
//
//   sample → pose (forward kinematics) → skin (DQS or LBS) → subdivide (Loop) →
//   stretch field → wrinkles → normals
//
// Surfaces. Skinning runs on the asset's vertices at level 0 (so the output keeps the asset's
// vertex order and count) and on the welded vertices at level ≥ 1 (subdivision must not tear at UV
// seams; docs/algorithms.md#seams). Stretch and wrinkles run on the welded surface: the refined one
// at level ≥ 1, the welded coarse one at level 0, whose result maps back to asset vertices. Output
// at level ≥ 1: the fine welded mesh (its first vertices are the welded coarse ones).
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "mesh/vertex_normal_plan.h"
#include "mesh/weld.h"
#include "pose/forward_kinematics.h"
#include "rig/rig.h"
#include "skin/skinning_job.h"
#include "subdiv/loop_subdivider.h"
#include "wrinkle/stretch_field.h"
#include "wrinkle/wrinkle_binding.h"
#include "wrinkle/wrinkle_curves.h"
#include "wrinkle/wrinkle_job.h"

namespace handcast {

struct DeformFrame;

// What one RunDeform of a plan with wrinkles writes: the wrinkled surface (out_*), the surface
// without them (the plain variant of a subscription: skinned and subdivided, the same stretch
// map), or both from one skin and subdivision: the plain copy is taken before the wrinkle stage,
// which then runs on the wrinkled one only. A plan without wrinkles has one output, plain.
struct DeformOutputs {
  bool wrinkled = true;
  bool plain = false;
};

struct DeformOptions {
  SkinningMethod skinning = SkinningMethod::kDualQuaternion;
  int subdiv_level = 0;         // 0..LoopSubdivider::kMaxLevel
  bool wrinkles = true;         // needs curves
  bool stretch_map = false;     // per output vertex compression max(0, 1 − λ1)
  WrinkleParams wrinkle;        // Wires exponent m, skin slack
  float r_min_override_m = -1;  // ≥ 0: replaces every curve's R_min (tuning, as the seed does)
};

class DeformPlan {
 public:
  // `curves` may be null (no wrinkles); `weights` must be valid for `rig`.
  static StatusOr<std::unique_ptr<DeformPlan>> Create(const Rig& rig, const SkinWeights& weights,
                                                      const WrinkleCurveSet* curves,
                                                      const DeformOptions& options);

  const DeformOptions& options() const { return options_; }
  int joint_count() const { return rig_->skeleton.joint_count(); }
  std::size_t output_vertex_count() const { return output_vertex_count_; }
  std::span<const std::uint32_t> output_indices() const { return output_indices_; }
  bool has_wrinkles() const { return binding_.has_value(); }
  const WrinkleBinding* binding() const { return binding_ ? &*binding_ : nullptr; }
  const Rig& rig() const { return *rig_; }

 private:
  friend struct DeformFrame;
  friend Status RunDeform(const DeformPlan&, const JointSample&, DeformFrame&, DeformOutputs);
  DeformPlan() = default;

  const Rig* rig_ = nullptr;  // outlives the plan
  DeformOptions options_;
  WeldedMesh weld_;
  // The skin domain: asset vertices at level 0, welded vertices at level ≥ 1.
  std::vector<glm::vec3> skin_rest_positions_;
  std::vector<glm::vec3> skin_rest_normals_;  // level 0 only
  std::vector<std::uint16_t> skin_joints_;
  std::vector<float> skin_weights_;
  std::optional<LoopSubdivider> subdivider_;  // level ≥ 1
  std::optional<StretchField> stretch_;       // when wrinkles or the stretch map are on
  std::optional<WrinkleBinding> binding_;
  std::size_t surface_vertex_count_ = 0;  // welded coarse (level 0) or fine
  std::span<const std::uint32_t> surface_indices_;
  std::optional<VertexNormalPlan> surface_normals_;  // level ≥ 1, or wrinkles at level 0
  // What the wrinkles can move (the bound vertices), for the normals after them.
  std::optional<VertexNormalPlan::Region> wrinkle_region_;
  std::size_t output_vertex_count_ = 0;
  std::vector<std::uint32_t> output_indices_;
};

// Wall-clock time of each stage of the last RunDeform, in microseconds.
struct DeformTimings {
  double pose_us = 0, skin_us = 0, subdiv_us = 0, stretch_us = 0, wrinkle_us = 0, normals_us = 0;
  double total_us() const {
    return pose_us + skin_us + subdiv_us + stretch_us + wrinkle_us + normals_us;
  }
};

// Every per-frame buffer, sized once for a plan (the frame allocates nothing after For()).
// Outputs: out_positions_m, out_normals (output_vertex_count), out_compression (same, when the
// plan has the stretch map on); plain_positions_m, plain_normals: views of the output without
// wrinkles (DeformOutputs::plain), into out_* when that is what out_* hold, else into
// plain_scratch_* or the skinned buffers (level 0); the plain stretch map is out_compression.
struct DeformFrame {
  static DeformFrame For(const DeformPlan& plan);

  std::vector<glm::mat4> posed_world, skin_transforms;
  std::vector<float> skin_scratch;
  std::vector<glm::vec3> skinned_positions, skinned_normals;  // skin domain
  std::vector<glm::vec3> surface_positions, surface_normals;  // welded or fine surface
  std::vector<glm::vec4> face_normals;                        // per surface triangle, scratch
  std::vector<SymmetricTensor2> triangle_tensor;
  std::vector<float> triangle_compression, surface_compression;
  WrinkleContext wrinkle;
  std::vector<glm::vec3> out_positions_m, out_normals;
  std::vector<float> out_compression;
  std::span<const glm::vec3> plain_positions_m, plain_normals;
  std::vector<glm::vec3> plain_scratch_positions, plain_scratch_normals;  // level ≥ 1, wrinkles
  DeformTimings timings;
};

// Runs every stage for one sample. The sample must have one angle triple per joint. `outputs`
// matters only for a plan with wrinkles (DeformOutputs); without `wrinkled` the wrinkle stage
// (and what only it needs) is skipped and out_* hold the plain surface.
Status RunDeform(const DeformPlan& plan, const JointSample& sample, DeformFrame& frame,
                 DeformOutputs outputs = {});

}  // namespace handcast
