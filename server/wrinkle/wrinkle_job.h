// The per-frame wrinkle job (after ozz-animation's SkinningJob: spans in, spans out, owns
// nothing, allocates nothing; Validate() checks, Run() works). It runs after skinning and
// subdivision, on the refined surface the binding was made for:
//
//   1. per curve c: compression across it, λ_c = Σ_t w_t · sqrt(d_tᵀ C_t d_t) over its
//      measurement triangles (area weights w_t, d_t the rest across direction in triangle t's
//      frame, C_t from StretchFieldJob);
//   2. the circular-arc fold of a strip of rest length l0 = 2 · width_m (the fold's footprint)
//      compressed by SoftenStretch(λ_c, compression_onset): h_c = FoldHeight(...)
//      (Rohmer et al. 2010, §5; arc_model.h for the R_min and height rules);
//   3. per bound vertex i and curve j reaching it: ΔP_ji = h_j · profile(d_ji) · n_i, n_i the
//      deformed unit normal, profile(d) = cos²(π/2 · d / width_m) (wrinkle_binding.h);
//   4. curves reaching the same vertex combine by Wires (Singh & Fiume 1998; the seed report's
//      equation 2, in its corrected form, docs/algorithms.md#wires-blending):
//        ΔP_i = Σ_j ‖ΔP_ji‖^m ΔP_ji / Σ_j ‖ΔP_ji‖^m,   0 when every ΔP_ji = 0.
//      All ΔP_ji of a vertex lie along n_i, so this is a scalar blend of a_j = h_j · profile_ji:
//      a_i = Σ a_j^(m+1) / Σ a_j^m, between their mean (m = 0) and their maximum (m → ∞).
//   5. out_i = in_i + a_i · n_i.
//
// Why a cos² cross-section and not the arc itself: the circular arc meets the flat skin at its
// rim with slope sinθ, a crease in the surface (and a seam in the shading) along the edge of
// every wrinkle, which overlapping curves would add up. cos² is 1 on the curve, falls to 0 with
// zero slope at d = width_m, and is close to the normalised arc near its crest; it depends on
// rest data only, so the binding evaluates it once.
//
// No compression, no wrinkle: when λ_c ≥ 1 − compression_onset, h_c is exactly 0, and so is the
// displacement of every vertex it reaches (a bind pose reproduces its input bit for bit).
// Vertices no curve reaches are copied unchanged. h_c is continuous and monotone in λ_c, and
// λ_c in the pose, so wrinkles grow and fade with the motion, never pop.
#pragma once

#include <glm/vec3.hpp>
#include <span>
#include <vector>

#include "core/status.h"
#include "wrinkle/stretch_field.h"
#include "wrinkle/wrinkle_binding.h"

namespace handcast {

struct WrinkleParams {
  float wires_exponent = 2.0f;      // m of the Wires blend, finite, ≥ 0
  float compression_onset = 0.03f;  // skin slack (arc_model.h SoftenStretch), in [0, 0.5]
};

// Per-curve state of the last Run(), sized once for a binding (Prepare). The job writes it; a
// tool or a debug overlay may read it.
struct WrinkleContext {
  std::vector<float> curve_stretch;   // λ_c across each curve (1: none; > 1: stretched)
  std::vector<float> curve_height_m;  // h_c of each curve

  void Prepare(const WrinkleBinding& binding) {
    curve_stretch.assign(binding.curve_count(), 1.0f);
    curve_height_m.assign(binding.curve_count(), 0.0f);
  }
};

struct WrinkleJob {
  const WrinkleBinding* binding = nullptr;
  WrinkleParams params;
  std::span<const SymmetricTensor2> triangle_tensor;  // triangle_count, from StretchFieldJob
  std::span<const glm::vec3> in_positions_m;          // deformed, vertex_count
  std::span<const glm::vec3> in_normals;              // deformed unit normals, vertex_count
  // vertex_count. May be the very same array as in_positions_m (in place), not a partial overlap.
  std::span<glm::vec3> out_positions_m;
  std::span<float> out_heights_m;     // optional (empty or vertex_count): a_i, for debugging
  WrinkleContext* context = nullptr;  // Prepare()d for `binding`

  Status Validate() const;
  void Run() const;  // requires Validate().ok()
};

}  // namespace handcast
