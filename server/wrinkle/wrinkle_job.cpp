#include "wrinkle/wrinkle_job.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <string>

#include "wrinkle/arc_model.h"

namespace handcast {
namespace {

template <typename A, typename B>
bool Overlap(std::span<A> a, std::span<B> b) {
  const auto* a0 = reinterpret_cast<const char*>(a.data());
  const auto* b0 = reinterpret_cast<const char*>(b.data());
  const auto* a1 = a0 + a.size_bytes();
  const auto* b1 = b0 + b.size_bytes();
  return std::less<const char*>()(a0, b1) && std::less<const char*>()(b0, a1);
}

std::string SizeMismatch(const char* what, std::size_t got, std::size_t want) {
  return std::string("WrinkleJob: ") + what + " has " + std::to_string(got) +
         " entries, expected " + std::to_string(want);
}

}  // namespace

Status WrinkleJob::Validate() const {
  if (binding == nullptr) return InvalidArgument("WrinkleJob: no binding");
  if (context == nullptr) return InvalidArgument("WrinkleJob: no context");
  const std::size_t nv = binding->vertex_count, nt = binding->triangle_count;
  if (context->curve_stretch.size() != binding->curve_count() ||
      context->curve_height_m.size() != binding->curve_count())
    return InvalidArgument("WrinkleJob: context is not prepared for this binding");
  if (triangle_tensor.size() != nt)
    return InvalidArgument(SizeMismatch("triangle_tensor", triangle_tensor.size(), nt));
  if (in_positions_m.size() != nv)
    return InvalidArgument(SizeMismatch("in_positions_m", in_positions_m.size(), nv));
  if (in_normals.size() != nv)
    return InvalidArgument(SizeMismatch("in_normals", in_normals.size(), nv));
  if (out_positions_m.size() != nv)
    return InvalidArgument(SizeMismatch("out_positions_m", out_positions_m.size(), nv));
  if (!out_heights_m.empty() && out_heights_m.size() != nv)
    return InvalidArgument(SizeMismatch("out_heights_m", out_heights_m.size(), nv));
  if (out_positions_m.data() != in_positions_m.data() && Overlap(out_positions_m, in_positions_m))
    return InvalidArgument("WrinkleJob: out_positions_m partially overlaps in_positions_m");
  if (Overlap(out_positions_m, in_normals))
    return InvalidArgument("WrinkleJob: out_positions_m overlaps in_normals");
  if (!std::isfinite(params.wires_exponent) || params.wires_exponent < 0.0f)
    return InvalidArgument("WrinkleJob: wires_exponent must be finite and >= 0");
  if (!(params.compression_onset >= 0.0f && params.compression_onset <= 0.5f))
    return InvalidArgument("WrinkleJob: compression_onset must be in [0, 0.5]");
  return Status::Ok();
}

void WrinkleJob::Run() const {
  const WrinkleBinding& b = *binding;
  // 1–2. Per curve: compression across it, then the fold height.
  for (std::size_t c = 0; c < b.curve_count(); ++c) {
    const std::uint32_t begin = b.measure_offsets[c], end = b.measure_offsets[c + 1];
    float lambda = 1.0f;
    if (begin < end) {
      float sum = 0.0f;
      for (std::uint32_t k = begin; k < end; ++k)
        sum += b.measure_weights[k] *
               StretchAlong(triangle_tensor[b.measure_triangles[k]], b.measure_directions[k]);
      lambda = sum;
    }
    const WrinkleBinding::Curve& curve = b.curves[c];
    const double softened = SoftenStretch(lambda, params.compression_onset);
    context->curve_stretch[c] = lambda;
    context->curve_height_m[c] =
        static_cast<float>(FoldHeight(softened, curve.rest_length_m, curve.fold));
  }

  // 3–5. Displace the bound vertices along their normals.
  if (out_positions_m.data() != in_positions_m.data())
    std::memcpy(out_positions_m.data(), in_positions_m.data(), in_positions_m.size_bytes());
  if (!out_heights_m.empty()) std::fill(out_heights_m.begin(), out_heights_m.end(), 0.0f);
  const float* heights = context->curve_height_m.data();
  const float m = params.wires_exponent;
  for (std::size_t i = 0; i < b.bound_vertices.size(); ++i) {
    const std::uint32_t begin = b.bound_offsets[i], end = b.bound_offsets[i + 1];
    float a;
    if (end - begin == 1) {
      a = heights[b.entry_curves[begin]] * b.entry_profiles[begin];
    } else {
      // Wires with every a_j scaled by the largest (so a_j^m cannot underflow): the ratio
      // Σ t^(m+1) / Σ t^m has a denominator ≥ 1.
      float a_max = 0.0f;
      for (std::uint32_t e = begin; e < end; ++e)
        a_max = std::max(a_max, heights[b.entry_curves[e]] * b.entry_profiles[e]);
      if (a_max <= 0.0f) continue;  // every ΔP_ji = 0: the 0/0 of the formula is 0
      float num = 0.0f, den = 0.0f;
      for (std::uint32_t e = begin; e < end; ++e) {
        const float t = heights[b.entry_curves[e]] * b.entry_profiles[e] / a_max;
        const float tm = std::pow(t, m);
        num += tm * t;
        den += tm;
      }
      a = a_max * (num / den);
    }
    if (!(a > 0.0f)) continue;
    const std::uint32_t v = b.bound_vertices[i];
    out_positions_m[v] = in_positions_m[v] + a * in_normals[v];
    if (!out_heights_m.empty()) out_heights_m[v] = a;
  }
}

}  // namespace handcast
