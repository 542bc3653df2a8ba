// The circular-arc fold model (Rohmer et al. 2010, §5; docs/algorithms.md#the-circular-arc-fold).
//
// A strip of rest length l0 across a wrinkle, compressed to l = λ·l0, buckles into a circular
// arc of radius r and half-angle θ that keeps its length:
//     l0 = 2·r·θ,   l = 2·r·sinθ   ⇒   sinθ / θ = λ,   r = l0 / (2θ),   h = r·(1 − cosθ).
// Examples: λ = 0.95 → h ≈ 0.135·l0, λ = 0.90 → h ≈ 0.187·l0; below λ = 2/π the arc passes a
// half circle.
//
// Rules that keep h(λ) continuous and monotone (non-increasing in λ, no popping):
//   - λ ≥ 1 (no compression): h = 0 exactly. λ ≤ 0 is treated as the limit λ → 0.
//   - θ ≤ kArcPeakHalfAngleRad ≈ 2.3311 (0.742·π), where tan(θ/2) = θ: the arc height
//     h/l0 = (1 − cosθ)/(2θ) peaks there (≈ 0.3623·l0, at λ ≈ 0.311) and would shrink again as
//     the arc closes into a circle; compression beyond it keeps the peak height. (h has zero
//     slope at its peak, so this clamp leaves h(λ) C¹.)
//   - R_min: r ≥ r_min_m ⇔ θ ≤ l0 / (2·r_min_m). Past that point the fold keeps the shape it
//     has when r reaches R_min (h = R_min·(1 − cos(l0 / 2R_min))); the compression it no longer
//     absorbs is left to neighbouring folds (more curves), so strong compression gives tighter,
//     lower folds instead of one huge one. Since θ ≤ θ*, r never falls below l0 / (2θ*) ≈
//     0.2145·l0 anyway: R_min only acts when it is larger than that. r_min_m = 0 disables it.
//     (h keeps its value at the clamp, its slope has a kink there.)
//   - max_height_m H: a smooth saturation h = H·tanh(h_arc / H) rather than a hard min(), so
//     that a deep fold keeps deepening a little as compression grows instead of stopping dead
//     at a kink; h < H always, and h ≈ h_arc (within (h_arc/H)²/3) well below H.
//
// Near λ = 1 the inextensible-strip model has h ∝ sqrt(1 − λ) (infinite slope): float noise in a
// bind pose (λ = 1 ± 1e-7) would already raise a visible fold. SoftenStretch() gives skin a
// little slack: compression below `onset` makes no fold, and a C¹ ramp above it makes h start
// linearly in the compression instead of as a square root, with slope at most
// (l0/4)·sqrt(1.5/onset) per unit of compression.
#pragma once

#include <limits>

namespace handcast {

// θ* where tan(θ/2) = θ: the half-angle of the highest circular-arc fold of a given l0.
inline constexpr double kArcPeakHalfAngleRad = 2.3311223704144226;

// Solves sinθ/θ = λ for θ ∈ [0, π] by safeguarded Newton from θ0 = sqrt(6(1 − λ)) (the
// series sinθ/θ ≈ 1 − θ²/6). Returns 0 for λ ≥ 1 (and for NaN), π for λ ≤ 0.
double SolveArcHalfAngle(double lambda);

struct FoldParams {
  double r_min_m = 0.0;                                           // ≥ 0; 0 = no R_min clamp
  double max_height_m = std::numeric_limits<double>::infinity();  // ≥ 0; infinity = no cap
};

struct Fold {
  double half_angle_rad = 0.0;  // θ actually used (after the clamps)
  double radius_m = 0.0;        // r = l0 / (2θ); 0 when there is no fold
  double arc_height_m = 0.0;    // r (1 − cosθ)
  double height_m = 0.0;        // after the max-height saturation
  bool radius_clamped = false;  // r was held at R_min
};

// The fold of a strip of rest length `rest_length_m` (> 0) compressed to λ·rest_length_m.
Fold ComputeFold(double lambda, double rest_length_m, const FoldParams& params);
// Just the height (the per-frame path).
inline double FoldHeight(double lambda, double rest_length_m, const FoldParams& params) {
  return ComputeFold(lambda, rest_length_m, params).height_m;
}

// Compression slack (see the header comment): with s = 1 − λ and s0 = onset ≥ 0,
//   s_eff = 0                    for s ≤ s0,
//         = (s − s0)² / (4·s0)   for s0 < s < 3·s0   (C¹ at both ends),
//         = s − 2·s0             for s ≥ 3·s0,
// returns 1 − s_eff. onset = 0 returns λ unchanged. Monotone and continuous in λ.
double SoftenStretch(double lambda, double onset);

}  // namespace handcast
