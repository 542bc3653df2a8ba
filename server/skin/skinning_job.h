// The per-frame skinning job (after ozz-animation's SkinningJob): it owns nothing and allocates
// nothing. Spans in, spans out; Validate() checks them, Run() does the work.
//
// Dual quaternion skinning (Kavan et al. 2008), with the two corrections of
// docs/algorithms.md#dual-quaternion-skinning:
//   - antipodality: each influence is flipped into the hemisphere of slot 0, which holds the
//     vertex's largest weight (PackInfluences sorts them; ValidateWeights checks), so a tiny
//     weight can never choose the hemisphere (the signs are a per-frame joint×joint table);
//   - normalisation: both parts are divided by ‖b0‖ (the seed's step 3, dividing bε by its own
//     norm, is wrong: every translation would come out with length 2).
// Positions: v' = v + 2·d0×(d0×v + a0·v) + 2·(a0·dε − aε·d0 + d0×dε); normals rotate only.
// Linear blend skinning (Σ w_i M_i v) is the baseline and an option.
#pragma once

#include <cstdint>
#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>
#include <span>

#include "core/status.h"
#include "skin/dual_quaternion.h"

namespace handcast {

enum class SkinningMethod { kDualQuaternion, kLinear };

struct SkinningJob {
  // Floats of scratch `joint_scratch` must hold: the per-frame joint table (12 per joint) and
  // the DQS hemisphere sign table (joint_count²).
  static std::size_t ScratchFloats(std::size_t joint_count);
  // True when Run() takes the AVX2 path (x86-64 with AVX2 and FMA, HANDCAST_SKIN_SCALAR unset).
  static bool UsesSimd();

  SkinningMethod method = SkinningMethod::kDualQuaternion;
  std::span<const glm::mat4> skin_transforms;  // per joint: posed_world * inverse_bind, rigid
  // DQS only, instead of skin_transforms: the joints' unit dual quaternions as they are (a test
  // can hand in q or -q for the same motion).
  std::span<const DualQuat> joint_dual_quats;
  std::span<float> joint_scratch;           // >= ScratchFloats(joint count)
  std::span<const std::uint16_t> joints;    // 4 per vertex, each < joint count
  std::span<const float> weights;           // 4 per vertex, sum 1, slot 0 the largest
  std::span<const glm::vec3> in_positions;  // metres, rest pose
  std::span<const glm::vec3> in_normals;    // unit; may be empty (then out_normals too)
  std::span<glm::vec3> out_positions;       // vertex count
  std::span<glm::vec3> out_normals;         // vertex count, or empty

  std::size_t joint_count() const {
    return joint_dual_quats.empty() ? skin_transforms.size() : joint_dual_quats.size();
  }
  Status Validate() const;
  // Checks the weight layout too (O(vertices)); Validate() checks only sizes.
  Status ValidateWeights() const;
  void Run() const;  // requires Validate().ok()
};

}  // namespace handcast
