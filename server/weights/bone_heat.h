// Automatic skin weights by heat equilibrium (Baran & Popović 2007, "Pinocchio").
//
// For each bone j: (−Δ + H) w_j = H p_j on the welded surface, Δ the cotangent Laplacian,
// H_ii = c / d(i)² with d the distance from vertex i to the nearest bone visible from it (the
// segment to it stays inside the mesh; tested by ray casts with Embree), H_ii = 0 where no bone
// is visible, and p_j(i) = 1 when j is that nearest bone (1/k for k tied bones). One sparse
// factorisation (Eigen) serves every bone. Then clamp to [0, 1], drop tiny weights, keep the 4
// largest and renormalise.
//
// A bone is the segment from a joint to its child; the bone's weights go to the joint (the
// parent end), matching how skinning transforms are indexed. Joints with no child carry none.
#pragma once

#include <functional>
#include <string_view>

#include "core/status.h"
#include "mesh/triangle_mesh.h"
#include "rig/rig.h"

namespace handcast {

struct BoneHeatOptions {
  double heat_c = 1.0;       // c in H_ii = c / d²  (Pinocchio's scaling)
  float min_weight = 0.01f;  // weights below this are dropped before renormalising
  bool visibility = true;    // ray-cast bone visibility (off: every bone counts as visible)
};

// Reports progress: stage name and fraction done in [0, 1].
using ProgressFn = std::function<void(std::string_view stage, double fraction)>;

// `mesh` in the asset's vertex order; welding by position happens inside and the result maps
// back to every asset vertex.
StatusOr<SkinWeights> ComputeBoneHeatWeights(const TriangleMesh& mesh, const Skeleton& skeleton,
                                             const BoneHeatOptions& options = {},
                                             const ProgressFn& progress = {});

}  // namespace handcast
