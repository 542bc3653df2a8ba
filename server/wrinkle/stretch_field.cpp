#include "wrinkle/stretch_field.h"

#include <algorithm>
#include <cmath>
#include <glm/geometric.hpp>
#include <string>

namespace handcast {

PrincipalStretches DecomposeStretch(const SymmetricTensor2& c) {
  // Eigenvalues of [[xx, xy], [xy, yy]]: mean ± sqrt(half_diff² + xy²).
  const float mean = 0.5f * (c.xx + c.yy);
  const float half_diff = 0.5f * (c.xx - c.yy);
  const float radius = std::sqrt(half_diff * half_diff + c.xy * c.xy);
  PrincipalStretches s;
  s.lambda_min = std::sqrt(std::max(mean - radius, 0.0f));
  s.lambda_max = std::sqrt(std::max(mean + radius, 0.0f));
  // Eigenvector of the larger eigenvalue, from whichever row of (C − μ I) is better conditioned:
  // (radius + half_diff, xy) when xx ≥ yy, else (xy, radius − half_diff). Both have length
  // ≥ radius, so they only vanish when C is isotropic.
  glm::vec2 v =
      half_diff >= 0.0f ? glm::vec2(radius + half_diff, c.xy) : glm::vec2(c.xy, radius - half_diff);
  const float len2 = glm::dot(v, v);
  if (len2 > 1e-30f) {
    v *= 1.0f / std::sqrt(len2);
  } else {
    v = glm::vec2(1.0f, 0.0f);
  }
  s.dir_max = v;
  s.dir_min = glm::vec2(-v.y, v.x);
  return s;
}

TriangleFrame MakeTriangleFrame(const glm::vec3& p0, const glm::vec3& p1, const glm::vec3& p2) {
  const glm::dvec3 d1 = glm::dvec3(p1) - glm::dvec3(p0);
  const glm::dvec3 d2 = glm::dvec3(p2) - glm::dvec3(p0);
  const glm::dvec3 n = glm::cross(d1, d2);
  const double twice_area = glm::length(n);
  const double len1 = glm::length(d1);
  TriangleFrame f;
  if (!(0.5 * twice_area >= static_cast<double>(kMinTriangleAreaM2)) || !(len1 > 0.0)) return f;
  const glm::dvec3 e1 = d1 / len1;
  const glm::dvec3 normal = n / twice_area;
  f.e1 = glm::vec3(e1);
  f.normal = glm::vec3(normal);
  f.e2 = glm::vec3(glm::cross(normal, e1));
  f.area_m2 = static_cast<float>(0.5 * twice_area);
  return f;
}

StatusOr<StretchField> StretchField::Create(std::span<const glm::vec3> rest_positions_m,
                                            std::span<const std::uint32_t> indices) {
  if (indices.size() % 3 != 0)
    return InvalidArgument("stretch field: index count " + std::to_string(indices.size()) +
                           " is not a multiple of 3");
  const std::size_t n = rest_positions_m.size();
  for (std::size_t i = 0; i < indices.size(); ++i)
    if (indices[i] >= n)
      return InvalidArgument("stretch field: indices[" + std::to_string(i) +
                             "] = " + std::to_string(indices[i]) + " is not < vertex count " +
                             std::to_string(n));
  for (std::size_t v = 0; v < n; ++v) {
    const glm::vec3& p = rest_positions_m[v];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      return InvalidArgument("stretch field: rest position " + std::to_string(v) +
                             " is not finite");
  }

  StretchField f;
  const std::size_t tris = indices.size() / 3;
  f.indices_.assign(indices.begin(), indices.end());
  f.inv_dm_.assign(tris, glm::vec3(0.0f));
  f.e1_.resize(tris);
  f.e2_.resize(tris);
  f.area_m2_.assign(tris, 0.0f);
  std::vector<double> area_sum(n, 0.0);
  for (std::size_t t = 0; t < tris; ++t) {
    const glm::vec3& p0 = rest_positions_m[indices[3 * t]];
    const glm::vec3& p1 = rest_positions_m[indices[3 * t + 1]];
    const glm::vec3& p2 = rest_positions_m[indices[3 * t + 2]];
    const TriangleFrame frame = MakeTriangleFrame(p0, p1, p2);
    f.e1_[t] = frame.e1;
    f.e2_[t] = frame.e2;
    if (frame.area_m2 == 0.0f) continue;
    // Dm = [[a, b], [0, c]]: the rest edges p1 − p0 = (a, 0) and p2 − p0 = (b, c) in the frame.
    const glm::dvec3 d1 = glm::dvec3(p1) - glm::dvec3(p0);
    const glm::dvec3 d2 = glm::dvec3(p2) - glm::dvec3(p0);
    const double a = glm::length(d1);
    const double b = glm::dot(d2, glm::dvec3(frame.e1));
    const double c = glm::dot(d2, glm::dvec3(frame.e2));
    if (!(c > 0.0)) continue;
    f.inv_dm_[t] = glm::vec3(static_cast<float>(1.0 / a), static_cast<float>(-b / (a * c)),
                             static_cast<float>(1.0 / c));
    f.area_m2_[t] = frame.area_m2;
    for (int k = 0; k < 3; ++k)
      area_sum[indices[3 * t + static_cast<std::size_t>(k)]] += frame.area_m2;
  }
  f.vertex_offsets_.assign(n + 1, 0);
  for (std::size_t t = 0; t < tris; ++t)
    if (f.area_m2_[t] > 0.0f)
      for (int k = 0; k < 3; ++k)
        ++f.vertex_offsets_[indices[3 * t + static_cast<std::size_t>(k)] + 1];
  for (std::size_t v = 0; v < n; ++v) f.vertex_offsets_[v + 1] += f.vertex_offsets_[v];
  f.vertex_triangles_.resize(f.vertex_offsets_[n]);
  f.vertex_weights_.resize(f.vertex_offsets_[n]);
  std::vector<std::uint32_t> fill(f.vertex_offsets_.begin(), f.vertex_offsets_.end() - 1);
  for (std::size_t t = 0; t < tris; ++t) {
    if (f.area_m2_[t] == 0.0f) continue;
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = indices[3 * t + static_cast<std::size_t>(k)];
      f.vertex_triangles_[fill[v]] = static_cast<std::uint32_t>(t);
      f.vertex_weights_[fill[v]++] = static_cast<float>(f.area_m2_[t] / area_sum[v]);
    }
  }
  return f;
}

namespace {

// C = FᵀF of triangle t (the header's Dm⁻ᵀ·G·Dm⁻¹). With Dm⁻¹ = [[a, b], [0, c]] and
// G = [[u·u, u·v], [u·v, v·v]] the Gram matrix of the deformed edges u, v:
inline SymmetricTensor2 Tensor(const std::uint32_t* idx, const glm::vec3* p,
                               const glm::vec3& inv_dm, std::size_t t) {
  const glm::vec3 q0 = p[idx[3 * t]];
  const glm::vec3 u = p[idx[3 * t + 1]] - q0;
  const glm::vec3 v = p[idx[3 * t + 2]] - q0;
  const float g11 = glm::dot(u, u), g12 = glm::dot(u, v), g22 = glm::dot(v, v);
  const float a = inv_dm.x, b = inv_dm.y, c = inv_dm.z;
  SymmetricTensor2 ct;
  ct.xx = a * a * g11;
  ct.xy = a * (g11 * b + g12 * c);
  ct.yy = g11 * b * b + 2.0f * g12 * b * c + g22 * c * c;
  return ct;
}

// max(0, 1 − λ1), λ1 = sqrt(mean − radius) alone (the map needs no directions). Written with
// value selects, not std::max, so that the loop over it vectorises (with -fno-trapping-math).
inline float Compression(const SymmetricTensor2& c) {
  const float mean = 0.5f * (c.xx + c.yy);
  const float half_diff = 0.5f * (c.xx - c.yy);
  float mu = mean - std::sqrt(half_diff * half_diff + c.xy * c.xy);
  mu = mu > 0.0f ? mu : 0.0f;
  const float compression = 1.0f - std::sqrt(mu);
  return compression > 0.0f ? compression : 0.0f;
}

}  // namespace

Status StretchFieldJob::Validate() const {
  if (field == nullptr) return InvalidArgument("StretchFieldJob: no field");
  const std::size_t nv = field->vertex_count(), nt = field->triangle_count();
  if (positions_m.size() != nv)
    return InvalidArgument("StretchFieldJob: positions_m has " +
                           std::to_string(positions_m.size()) + " entries, expected " +
                           std::to_string(nv));
  if (triangle_tensor.size() != nt)
    return InvalidArgument("StretchFieldJob: triangle_tensor has " +
                           std::to_string(triangle_tensor.size()) + " entries, expected " +
                           std::to_string(nt));
  if (!triangle_stretches.empty() && triangle_stretches.size() != nt)
    return InvalidArgument("StretchFieldJob: triangle_stretches must be empty or triangle_count");
  if (!triangle_compression_dir.empty() && triangle_compression_dir.size() != nt)
    return InvalidArgument(
        "StretchFieldJob: triangle_compression_dir must be empty or triangle_count");
  if (!vertex_compression.empty() && vertex_compression.size() != nv)
    return InvalidArgument("StretchFieldJob: vertex_compression must be empty or vertex_count");
  if (!triangle_compression.empty() && triangle_compression.size() != nt)
    return InvalidArgument("StretchFieldJob: triangle_compression must be empty or triangle_count");
  if (!vertex_compression.empty() && triangle_compression.empty())
    return InvalidArgument(
        "StretchFieldJob: vertex_compression needs triangle_compression (triangle_count)");
  if (!triangles.empty()) {
    if (!triangle_stretches.empty() || !triangle_compression_dir.empty() ||
        !vertex_compression.empty() || !triangle_compression.empty())
      return InvalidArgument("StretchFieldJob: a triangle subset computes tensors only");
    for (std::uint32_t t : triangles)
      if (t >= nt)
        return InvalidArgument("StretchFieldJob: triangles holds " + std::to_string(t) +
                               ", not < triangle_count " + std::to_string(nt));
  }
  return Status::Ok();
}

void StretchFieldJob::Run() const {
  const StretchField& f = *field;
  const std::size_t nt = f.triangle_count();
  const std::uint32_t* idx = f.indices_.data();
  const glm::vec3* p = positions_m.data();
  const glm::vec3* inv_dm = f.inv_dm_.data();
  const float* area = f.area_m2_.data();

  if (!triangles.empty()) {
    for (std::uint32_t t : triangles)
      triangle_tensor[t] = area[t] > 0.0f ? Tensor(idx, p, inv_dm[t], t) : SymmetricTensor2{};
    return;
  }
  // Degenerate rest triangles (no frame) get C = I: no stretch, and no weight in the map.
  for (std::size_t t = 0; t < nt; ++t)
    triangle_tensor[t] = area[t] > 0.0f ? Tensor(idx, p, inv_dm[t], t) : SymmetricTensor2{};
  if (!triangle_compression.empty()) {
    // A separate streaming pass (no gathers), so the two square roots vectorise.
    float* tc = triangle_compression.data();
    const SymmetricTensor2* ct = triangle_tensor.data();
    for (std::size_t t = 0; t < nt; ++t) tc[t] = Compression(ct[t]);
    if (!vertex_compression.empty()) {
      const std::uint32_t* offsets = f.vertex_offsets_.data();
      const std::uint32_t* tris = f.vertex_triangles_.data();
      const float* weights = f.vertex_weights_.data();
      for (std::size_t v = 0; v < vertex_compression.size(); ++v) {
        float sum = 0.0f;
        for (std::uint32_t k = offsets[v]; k < offsets[v + 1]; ++k) sum += weights[k] * tc[tris[k]];
        vertex_compression[v] = sum;
      }
    }
  }

  const bool want_stretch = !triangle_stretches.empty();
  const bool want_dir = !triangle_compression_dir.empty();
  if (!want_stretch && !want_dir) return;
  for (std::size_t t = 0; t < nt; ++t) {
    const PrincipalStretches s = DecomposeStretch(triangle_tensor[t]);
    if (want_stretch) triangle_stretches[t] = s;
    if (want_dir) triangle_compression_dir[t] = f.RestDirection(t, s.dir_min);
  }
}

}  // namespace handcast
