#include "wrinkle/arc_model.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace handcast {
namespace {

// sinθ/θ and its derivative (θ cosθ − sinθ)/θ², by their series where the closed forms cancel.
double Sinc(double t) {
  if (t < 1e-4) return 1.0 - t * t / 6.0;
  return std::sin(t) / t;
}
double SincDerivative(double t) {
  if (t < 1e-3) return -t / 3.0 + t * t * t / 30.0;
  return (t * std::cos(t) - std::sin(t)) / (t * t);
}

}  // namespace

double SolveArcHalfAngle(double lambda) {
  if (!(lambda < 1.0)) return 0.0;  // also NaN
  if (lambda <= 0.0) return std::numbers::pi;
  // sinθ/θ falls monotonically from 1 to 0 on [0, π]: keep a bracket and fall back to bisection
  // whenever a Newton step would leave it (the derivative vanishes at θ = 0, where λ → 1).
  double lo = 0.0, hi = std::numbers::pi;
  double t = std::min(std::sqrt(6.0 * (1.0 - lambda)), 0.5 * (lo + hi) + 1.0);
  for (int iter = 0; iter < 60; ++iter) {
    const double f = Sinc(t) - lambda;
    if (f > 0.0)
      lo = t;
    else
      hi = t;
    if (f == 0.0) break;
    const double df = SincDerivative(t);
    double next = df < 0.0 ? t - f / df : 0.5 * (lo + hi);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    const double step = std::abs(next - t);
    t = next;
    if (step <= 1e-15 * std::max(t, 1e-300)) break;
  }
  return t;
}

Fold ComputeFold(double lambda, double rest_length_m, const FoldParams& params) {
  Fold fold;
  if (!(rest_length_m > 0.0)) return fold;
  double theta = SolveArcHalfAngle(lambda);
  if (theta <= 0.0) return fold;
  theta = std::min(theta, kArcPeakHalfAngleRad);
  if (params.r_min_m > 0.0) {
    const double theta_at_r_min = rest_length_m / (2.0 * params.r_min_m);  // l0 = 2 R_min θ
    if (theta > theta_at_r_min) {
      theta = theta_at_r_min;
      fold.radius_clamped = true;
    }
  }
  fold.half_angle_rad = theta;
  fold.radius_m = rest_length_m / (2.0 * theta);
  // 1 − cosθ = 2 sin²(θ/2) does not cancel for small θ.
  const double s = std::sin(0.5 * theta);
  fold.arc_height_m = fold.radius_m * 2.0 * s * s;
  const double cap = params.max_height_m;
  if (!(cap > 0.0)) {
    fold.height_m = 0.0;
  } else if (std::isinf(cap)) {
    fold.height_m = fold.arc_height_m;
  } else {
    fold.height_m = cap * std::tanh(fold.arc_height_m / cap);
  }
  return fold;
}

double SoftenStretch(double lambda, double onset) {
  if (!(onset > 0.0) || std::isnan(lambda)) return lambda;
  const double s = 1.0 - lambda;
  if (s <= onset) return 1.0;  // within the slack, or stretched: no fold
  const double s_eff =
      s < 3.0 * onset ? (s - onset) * (s - onset) / (4.0 * onset) : s - 2.0 * onset;
  return 1.0 - s_eff;
}

}  // namespace handcast
