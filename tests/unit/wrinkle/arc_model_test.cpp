#include "wrinkle/arc_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace handcast {
namespace {

// The arc's closed form, parametrised by its half-angle: λ = sinθ/θ, h/l0 = (1 − cosθ)/(2θ).
double LambdaOf(double theta) { return std::sin(theta) / theta; }
double HeightOverL0(double theta) { return (1.0 - std::cos(theta)) / (2.0 * theta); }

// θ for a given λ by plain bisection (independent of the solver's Newton iteration).
double BisectTheta(double lambda) {
  double lo = 1e-12, hi = std::numbers::pi;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (LambdaOf(mid) > lambda ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

constexpr double kL0 = 0.008;  // an 8 mm strip: a 4 mm half-width wrinkle
const FoldParams kUnclamped{};

TEST(ArcModel, MatchesClosedFormWithinOnePercent) {
  for (double lambda : {0.99, 0.95, 0.9, 0.8, 0.7}) {
    const double theta = BisectTheta(lambda);
    const double expected = HeightOverL0(theta) * kL0;
    const double h = FoldHeight(lambda, kL0, kUnclamped);
    EXPECT_NEAR(h, expected, 0.01 * expected) << "lambda " << lambda;
    EXPECT_NEAR(SolveArcHalfAngle(lambda), theta, 1e-9) << "lambda " << lambda;
  }
  // And the other way round: pick θ, derive λ, solve back.
  for (double theta = 0.05; theta < kArcPeakHalfAngleRad; theta += 0.05) {
    const double h = FoldHeight(LambdaOf(theta), kL0, kUnclamped);
    EXPECT_NEAR(h, HeightOverL0(theta) * kL0, 1e-3 * HeightOverL0(theta) * kL0)
        << "theta " << theta;
  }
}

TEST(ArcModel, ReproducesTheNotesExamples) {
  // docs/algorithms.md#the-circular-arc-fold: λ = 0.95 → h ≈ 0.135·l0, λ = 0.90 → h ≈ 0.187·l0.
  EXPECT_NEAR(FoldHeight(0.95, kL0, kUnclamped) / kL0, 0.135, 0.001);
  EXPECT_NEAR(FoldHeight(0.90, kL0, kUnclamped) / kL0, 0.187, 0.001);
  // Below λ = 2/π the arc passes a half circle (θ > π/2).
  EXPECT_GT(SolveArcHalfAngle(2.0 / std::numbers::pi - 1e-6), std::numbers::pi / 2);
  EXPECT_LT(SolveArcHalfAngle(2.0 / std::numbers::pi + 1e-6), std::numbers::pi / 2);
}

TEST(ArcModel, NoCompressionNoFold) {
  for (double lambda : {1.0, 1.0000001, 1.2, 3.0, 1e30, std::nan("")}) {
    const Fold f = ComputeFold(lambda, kL0, kUnclamped);
    EXPECT_EQ(f.height_m, 0.0) << lambda;
    EXPECT_EQ(f.half_angle_rad, 0.0) << lambda;
  }
  EXPECT_EQ(FoldHeight(0.5, 0.0, kUnclamped), 0.0);  // no strip
  // Just below 1 the fold is tiny (h ≈ l0·sqrt(6(1 − λ))/4), not zero.
  EXPECT_NEAR(FoldHeight(1.0 - 1e-8, kL0, kUnclamped), kL0 * std::sqrt(6e-8) / 4,
              1e-3 * kL0 * std::sqrt(6e-8));
}

TEST(ArcModel, MonotoneAndContinuous) {
  // Finely sampled λ from 1.05 down to −0.05: h never decreases as compression grows, and no
  // step between neighbours exceeds what h ∝ sqrt(1 − λ) allows at the steepest point, λ → 1
  // (l0·sqrt(6·Δλ)/4 ≈ 0.0061·l0 for Δλ = 1e-4).
  const double step = 1e-4;
  double prev = FoldHeight(1.05, kL0, kUnclamped);
  double max_jump = 0.0;
  for (double lambda = 1.05 - step; lambda > -0.05; lambda -= step) {
    const double h = FoldHeight(lambda, kL0, kUnclamped);
    ASSERT_GE(h, prev - 1e-15) << "lambda " << lambda;
    max_jump = std::max(max_jump, h - prev);
    prev = h;
  }
  EXPECT_LT(max_jump, 0.0065 * kL0);
  // The height peaks at θ* (tan(θ*/2) = θ*) and stays there: ≈ 0.3623·l0 for any λ ≤ 0.311.
  EXPECT_NEAR(std::tan(kArcPeakHalfAngleRad / 2), kArcPeakHalfAngleRad, 1e-12);
  EXPECT_NEAR(FoldHeight(0.2, kL0, kUnclamped) / kL0, 0.36231, 1e-4);
  EXPECT_NEAR(FoldHeight(0.0, kL0, kUnclamped) / kL0, 0.36231, 1e-4);
  EXPECT_NEAR(FoldHeight(-1.0, kL0, kUnclamped) / kL0, 0.36231, 1e-4);
}

TEST(ArcModel, SoftenedOnsetIsLipschitz) {
  // With slack s0 = 0.01 the fold starts linearly: over the whole range no step of Δλ = 1e-4
  // changes h by more than 4e-4·l0 (the ramp's slope is ≈ l0·sqrt(1.5/s0)/4 ≈ 3.1·l0).
  const double onset = 0.01, step = 1e-4;
  double prev = FoldHeight(SoftenStretch(1.0, onset), kL0, kUnclamped);
  EXPECT_EQ(prev, 0.0);
  double max_jump = 0.0;
  for (double lambda = 1.0 - step; lambda > 0.0; lambda -= step) {
    const double h = FoldHeight(SoftenStretch(lambda, onset), kL0, kUnclamped);
    ASSERT_GE(h, prev - 1e-15) << lambda;
    max_jump = std::max(max_jump, h - prev);
    prev = h;
  }
  EXPECT_LT(max_jump, 4e-4 * kL0);
  // Exactly zero inside the slack, continuous value and slope at both ends of the ramp.
  EXPECT_EQ(SoftenStretch(0.995, onset), 1.0);
  EXPECT_EQ(SoftenStretch(1.0 - onset, onset), 1.0);
  EXPECT_EQ(SoftenStretch(1.3, onset), 1.0);
  for (double s : {onset, 3 * onset}) {
    const double e = 1e-7;
    const double left = (SoftenStretch(1 - s + e, onset) - SoftenStretch(1 - s + 2 * e, onset)) / e;
    const double right =
        (SoftenStretch(1 - s - 2 * e, onset) - SoftenStretch(1 - s - e, onset)) / e;
    EXPECT_NEAR(left, right, 1e-4) << "slope at s = " << s;
  }
  EXPECT_NEAR(SoftenStretch(0.9, onset), 0.9 + 2 * onset, 1e-12);  // past the ramp: shifted
  EXPECT_EQ(SoftenStretch(0.9, 0.0), 0.9);
}

TEST(ArcModel, RMinClampGivesLowerFoldAndStaysContinuous) {
  // l0 = 8 mm, R_min = 3 mm: r = l0/(2θ) reaches R_min at θc = l0/(2 R_min) = 4/3 rad,
  // i.e. at λc = sin(θc)/θc ≈ 0.7293.
  const FoldParams p{0.003};
  const double theta_c = kL0 / (2 * 0.003);
  const double lambda_c = LambdaOf(theta_c);
  const double h_c = 0.003 * (1 - std::cos(theta_c));  // ≈ 2.30 mm
  // Above λc the clamp does nothing.
  for (double lambda : {0.99, 0.9, 0.8, lambda_c + 1e-6}) {
    const Fold f = ComputeFold(lambda, kL0, p);
    EXPECT_FALSE(f.radius_clamped) << lambda;
    EXPECT_DOUBLE_EQ(f.height_m, FoldHeight(lambda, kL0, kUnclamped)) << lambda;
    EXPECT_GE(f.radius_m, 0.003);
  }
  // Below it: r = R_min, θ = θc, h held at R_min(1 − cos θc), lower than the free arc.
  for (double lambda : {lambda_c - 1e-6, 0.6, 0.4, 0.1}) {
    const Fold f = ComputeFold(lambda, kL0, p);
    EXPECT_TRUE(f.radius_clamped) << lambda;
    EXPECT_NEAR(f.radius_m, 0.003, 1e-12);
    EXPECT_NEAR(f.half_angle_rad, theta_c, 1e-12);
    EXPECT_NEAR(f.height_m, h_c, 1e-9);
    EXPECT_LT(f.height_m, FoldHeight(lambda, kL0, kUnclamped) + 1e-9);
  }
  EXPECT_LT(FoldHeight(0.4, kL0, p), FoldHeight(0.4, kL0, kUnclamped) - 0.0003);
  // Continuous across λc.
  EXPECT_NEAR(FoldHeight(lambda_c + 1e-7, kL0, p), FoldHeight(lambda_c - 1e-7, kL0, p), 1e-8);
  // A small R_min (< l0 / (2θ*) ≈ 1.72 mm here) never acts.
  EXPECT_FALSE(ComputeFold(0.05, kL0, FoldParams{0.0006}).radius_clamped);
}

TEST(ArcModel, MaxHeightSaturatesSmoothly) {
  const double cap = 0.0012;
  const FoldParams p{0.0, cap};
  // Well below the cap the arc height passes nearly unchanged (within (h/H)²/3).
  const double small = FoldHeight(0.999, kL0, kUnclamped);  // ≈ 0.15 mm
  EXPECT_NEAR(FoldHeight(0.999, kL0, p), small, small * (small / cap) * (small / cap) / 3 + 1e-12);
  // Above it: H·tanh(h_arc/H), never more than H. The free arc at λ = 0.8 is ≈ 2.0 mm.
  const Fold f = ComputeFold(0.8, kL0, p);
  EXPECT_NEAR(f.arc_height_m, HeightOverL0(BisectTheta(0.8)) * kL0, 1e-9);
  EXPECT_NEAR(f.height_m, cap * std::tanh(f.arc_height_m / cap), 1e-15);
  EXPECT_LT(f.height_m, cap);
  // Monotone, below the cap and C¹ at every λ (no kink where a hard min() would be).
  double prev = 0.0, prev_slope = 0.0;
  for (double lambda = 1.0; lambda > 0.32; lambda -= 1e-3) {
    const double h = FoldHeight(lambda, kL0, p);
    ASSERT_GE(h, prev);
    ASSERT_LT(h, cap);
    const double slope = h - prev;
    if (lambda < 0.95) {
      ASSERT_LT(std::abs(slope - prev_slope), 2e-6) << lambda;  // ≤ 0.2% of H per step
    }
    prev = h;
    prev_slope = slope;
  }
  EXPECT_EQ(FoldHeight(0.5, kL0, FoldParams{0.0, 0.0}), 0.0);
}

}  // namespace
}  // namespace handcast
